// The one exception type of splitray: thrown inside the libraries, caught at each
// process's edge, printed as one line.
#pragma once

#include <stdexcept>
#include <string>

namespace splitray {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A message from a library made one line: line breaks become "; ", tabs blanks.
std::string one_line(const std::string& s);

}  // namespace splitray
