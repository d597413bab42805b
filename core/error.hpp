#pragma once
// Two kinds of failure, kept apart.
// - fxr::Error: what fxr reports to a user. The message is the whole story: it
//   names the file, key or value at fault, so `main` prints it on one line and
//   exits non-zero.
// - FXR_CHECK(cond): an invariant of fxr's own code. A failure is a bug, not
//   bad input: it throws fxr::InternalError with the condition, file and line.
#include <stdexcept>
#include <string>

namespace fxr {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class InternalError : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

[[noreturn]] inline void check_failed(const char* condition, const char* file, int line) {
  throw InternalError(std::string(file) + ":" + std::to_string(line) + ": check failed: " + condition);
}

}  // namespace fxr

#define FXR_CHECK(condition) ((condition) ? void(0) : ::fxr::check_failed(#condition, __FILE__, __LINE__))
