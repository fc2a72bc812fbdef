// Atomic output: write to PATH.tmp.<pid>, flush, fsync, rename over PATH.
// A reader (or a crash) sees either the old file or the new one, never a torn one.
#pragma once

#include <string>
#include <string_view>

namespace depaint::io {

// Throws std::runtime_error naming the path on any failure.
void write_file_atomic(const std::string& path, std::string_view contents);
std::string read_file(const std::string& path);  // throws naming the path
// Create DIR (and parents) and check it is writable; throws naming DIR.
void ensure_writable_dir(const std::string& dir);

}  // namespace depaint::io
