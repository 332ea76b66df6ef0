# render/: the Vulkan renderer.
