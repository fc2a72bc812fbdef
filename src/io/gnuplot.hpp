// Talking to gnuplot safely: the one quoting function for user text (titles,
// labels, folder names, paths) and the one launcher, shared by `plot` and
// `report`, and the output terminal chosen from a file's extension.
#pragma once

#include <string>

namespace depaint::io {

// A gnuplot single-quoted string literal holding `text`. Inside single quotes
// gnuplot expands nothing (no backquotes, no @macros, no backslash escapes);
// ' is doubled, and control characters (a newline would end the command and
// start the next one) become spaces. Every piece of user text must pass here.
std::string gp_quote(const std::string& text);
// `text` with its control characters as spaces: for user text in the comment
// lines of a gnuplot data file (a newline there would start a data line).
std::string one_line(const std::string& text);

// The `set terminal ...` line for a picture at `path`, from its extension:
// .png (pngcairo), .pdf (pdfcairo), .svg (svg); width and height in pixels
// (PDF: at 100 px per inch). Throws naming the extension and the choices.
std::string gnuplot_terminal(const std::string& path, int width, int height, const std::string& font = ",10");
// The extension gnuplot_terminal accepts for `path` (".png", ".pdf", ".svg"), or throws.
std::string plot_extension(const std::string& path);

// Runs `gnuplot SCRIPT` (no shell; stdin and stdout /dev/null, stderr to
// `err_path`). Throws "gnuplot not found: apt-get install gnuplot-nox" when it
// is not on PATH, and gnuplot's stderr when it fails.
void run_gnuplot(const std::string& script_path, const std::string& err_path);

}  // namespace depaint::io
