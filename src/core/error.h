// Error type for user-facing failures: the message names the input and the problem.
#pragma once

#include <stdexcept>
#include <string>

namespace inspire {

// Thrown for any bad input a user can give (a file, a flag, a library, a request).
// The CLI prints what() as one line and exits non-zero; the server maps it to a 4xx.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace inspire
