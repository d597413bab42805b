#pragma once
// One exception family for everything fxr reports to a user. The message is the
// whole story: it names the file, key or value at fault, so `main` can print it
// on one line and exit non-zero.
#include <stdexcept>
#include <string>

namespace fxr {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace fxr
