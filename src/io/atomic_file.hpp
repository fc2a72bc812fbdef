// Atomic output: write to PATH.tmp.<pid>, flush, fsync, rename over PATH.
// A reader (or a crash) sees either the old file or the new one, never a torn one.
#pragma once

#include <stdexcept>
#include <string>
#include <string_view>

namespace depaint::io {

// An unreadable or unwritable path (what() names it): bad input, exit code 2 in
// the CLI, so an invalid_argument.
struct FileError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

// Throws FileError naming the path on any failure.
void write_file_atomic(const std::string& path, std::string_view contents);
std::string read_file(const std::string& path);  // throws FileError naming the path
// Create DIR (and parents) and check it is writable; throws FileError naming DIR.
void ensure_writable_dir(const std::string& dir);

}  // namespace depaint::io
