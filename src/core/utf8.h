// UTF-8 checks for text we do not control (file names): POSIX names are bytes, JSON and HTML are
// UTF-8, so names that are not valid UTF-8 are shown escaped in messages.
#pragma once

#include <string>

namespace gth {

bool IsValidUtf8(const std::string& s);
// `s` with every byte that is not part of a valid UTF-8 sequence written as \xNN.
std::string EscapeInvalidUtf8(const std::string& s);

}  // namespace gth
