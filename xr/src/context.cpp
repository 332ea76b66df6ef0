#include "context_impl.hpp"

namespace posesynth::xr {

const char* stateName(SessionState state) {
    switch (state) {
        case SessionState::Unknown:
            return "UNKNOWN";
        case SessionState::Idle:
            return "IDLE";
        case SessionState::Ready:
            return "READY";
        case SessionState::Synchronized:
            return "SYNCHRONIZED";
        case SessionState::Visible:
            return "VISIBLE";
        case SessionState::Focused:
            return "FOCUSED";
        case SessionState::Stopping:
            return "STOPPING";
        case SessionState::LossPending:
            return "LOSS_PENDING";
        case SessionState::Exiting:
            return "EXITING";
        case SessionState::Lost:
            return "LOST";
    }
    return "?";
}

// ------------------------------------------------------------------------- Context

Context::Context(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Context::~Context() = default;

core::Result<std::unique_ptr<Context>> Context::create(const ContextOptions& options) {
    auto impl = std::make_unique<Impl>();
    impl->options = options;
    core::Status s = impl->createInstance();
    if (!s) return s;
    return std::unique_ptr<Context>(new Context(std::move(impl)));
}

const std::string& Context::runtimeName() const {
    return impl_->runtimeName;
}
const std::string& Context::runtimeManifest() const {
    return impl_->manifest;
}
const std::string& Context::systemName() const {
    return impl_->systemName;
}
const std::vector<std::string>& Context::enabledExtensions() const {
    return impl_->extensions;
}
bool Context::extensionEnabled(const char* name) const {
    return impl_->hasExtension(name);
}
GraphicsApi Context::graphicsApi() const {
    return impl_->api;
}
uint32_t Context::recommendedWidth() const {
    return impl_->recommendedWidth;
}
uint32_t Context::recommendedHeight() const {
    return impl_->recommendedHeight;
}
const char* Context::floorSpaceKind() const {
    return impl_->floorKind;
}
const char* Context::hostClockMissing() const {
    return impl_->hostClockMissing();
}
bool Context::xrTimeToHostNs(int64_t xrTime, int64_t& hostNs) {
    return impl_->xrTimeToHostNs(xrTime, hostNs);
}
bool Context::hostNsToXrTime(int64_t hostNs, int64_t& xrTime) {
    return impl_->hostNsToXrTime(hostNs, xrTime);
}
const char* Context::trackersMissing() const {
    return impl_->trackersMissing();
}
const char* Context::handTrackingMissing() const {
    return impl_->handTrackingMissing();
}
bool Context::pacedByLayer() const {
    return impl_->pacedByLayer;
}

core::Result<VulkanRequirements> Context::vulkanRequirements() {
    return impl_->vulkanRequirements();
}
core::Status Context::createVulkanInstance(const VkInstanceCreateInfo& info, VkInstance* instance) {
    if (impl_->instance == XR_NULL_HANDLE || impl_->api == GraphicsApi::Headless)
        return core::Status::error("createVulkanInstance: no OpenXR instance with a Vulkan extension");
    return impl_->createVulkanInstance(info, instance);
}
core::Result<VkPhysicalDevice> Context::physicalDevice(VkInstance instance) {
    if (impl_->instance == XR_NULL_HANDLE || impl_->api == GraphicsApi::Headless)
        return core::Result<VkPhysicalDevice>::failure("physicalDevice: no OpenXR instance with a Vulkan extension");
    return impl_->physicalDevice(instance);
}
core::Status Context::createVulkanDevice(VkPhysicalDevice pd, const VkDeviceCreateInfo& info, VkDevice* device) {
    if (impl_->instance == XR_NULL_HANDLE || impl_->api == GraphicsApi::Headless)
        return core::Status::error("createVulkanDevice: no OpenXR instance with a Vulkan extension");
    return impl_->createVulkanDevice(pd, info, device);
}

core::Status Context::beginSession(const VulkanBinding& binding) {
    if (impl_->session != XR_NULL_HANDLE) return core::Status::error("beginSession: a session exists already");
    if (impl_->api != GraphicsApi::VulkanEnable2 && impl_->api != GraphicsApi::VulkanEnable)
        return core::Status::error("beginSession: the context was created headless; use beginHeadlessSession()");
    if (binding.instance == VK_NULL_HANDLE || binding.physicalDevice == VK_NULL_HANDLE ||
        binding.device == VK_NULL_HANDLE)
        return core::Status::error("beginSession: the Vulkan binding has a null instance, physical device or device");
    impl_->binding = binding;
    impl_->sessionHeadless = false;
    impl_->sessionWanted = true;
    core::Status s = impl_->createSession();
    if (!s) {
        impl_->destroySession();
        impl_->sessionWanted = false;
    }
    return s;
}

void Context::setGraphicsRebuild(GraphicsRebuild rebuild) {
    impl_->rebuildGraphics = std::move(rebuild);
}

core::Status Context::beginHeadlessSession() {
    if (impl_->session != XR_NULL_HANDLE) return core::Status::error("beginHeadlessSession: a session exists already");
    if (impl_->api != GraphicsApi::Headless)
        return core::Status::error("beginHeadlessSession: create the context with ContextOptions::headless = true");
    impl_->sessionHeadless = true;
    impl_->sessionWanted = true;
    core::Status s = impl_->createSession();
    if (!s) {
        impl_->destroySession();
        impl_->sessionWanted = false;
    }
    return s;
}

PollResult Context::pollEvents() {
    PollResult r = impl_->pollEvents();
    impl_->stats.failedCalls = impl_->log.failures;
    return r;
}
SessionState Context::state() const {
    return impl_->state;
}
bool Context::isRunning() const {
    return impl_->running && impl_->session != XR_NULL_HANDLE && !impl_->lost;
}
bool Context::requestExit() {
    return impl_->requestExit();
}

FrameTiming Context::waitFrame() {
    return impl_->waitFrame();
}
bool Context::beginFrame() {
    return impl_->beginFrame();
}
bool Context::syncInput(const FrameTiming& t, core::Rig& rig, FrameInput& input) {
    return impl_->syncInput(t, rig, input);
}
const Views& Context::locateViews(const FrameTiming& t) {
    return impl_->locateViews(t);
}
const std::array<SwapchainImages, 2>& Context::swapchains() const {
    return impl_->swapchains;
}
uint32_t Context::swapchainGeneration() const {
    return impl_->swapchainGeneration;
}
int32_t Context::acquireImage(int eye) {
    return impl_->acquireImage(eye);
}
bool Context::waitImage(int eye) {
    return impl_->waitImage(eye);
}
bool Context::releaseImage(int eye) {
    return impl_->releaseImage(eye);
}
bool Context::endFrame(const Views* rendered) {
    return impl_->endFrame(rendered);
}

const CallRecord& Context::lastError() const {
    return impl_->log.lastFailure;
}
std::string Context::lastErrorMessage() const {
    if (!impl_->recoveryError.empty() && impl_->lost) return impl_->recoveryError;
    if (impl_->log.lastFailure.call == nullptr) return {};
    return describe(impl_->log.lastFailure);
}
const ContextStats& Context::stats() const {
    impl_->stats.failedCalls = impl_->log.failures;
    return impl_->stats;
}

}  // namespace posesynth::xr
