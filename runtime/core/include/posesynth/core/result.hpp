#pragma once
// Expected failures (files, configs, packets) come back as a Status or Result carrying a message
// that names what is wrong; programmer errors assert.

#include <cassert>
#include <optional>
#include <string>
#include <utility>

namespace posesynth::core {

class Status {
public:
    Status() = default;
    static Status ok() { return {}; }
    static Status error(std::string message) {
        Status s;
        s.message_ = std::move(message);
        s.failed_ = true;
        return s;
    }
    bool isOk() const { return !failed_; }
    explicit operator bool() const { return !failed_; }
    const std::string& message() const { return message_; }

private:
    std::string message_;
    bool failed_ = false;
};

template <class T>
class Result {
public:
    Result(T value) : value_(std::move(value)) {}                 // NOLINT: implicit by design
    Result(Status error) : error_(std::move(error)) { assert(!error_.isOk()); }  // NOLINT
    static Result failure(std::string message) { return Result(Status::error(std::move(message))); }

    bool isOk() const { return value_.has_value(); }
    explicit operator bool() const { return isOk(); }
    T& value() {
        assert(isOk());
        return *value_;
    }
    const T& value() const {
        assert(isOk());
        return *value_;
    }
    T* operator->() { return &value(); }
    const T* operator->() const { return &value(); }
    const std::string& message() const { return error_.message(); }
    const Status& status() const { return error_; }

private:
    std::optional<T> value_;
    Status error_;
};

}  // namespace posesynth::core
