// Drawing with gnuplot without ever handing it user text as code.
//
// gnuplot's `system()`, backquotes and macros run whatever a script says, so the script is
// built from constants only. Every string that comes from a user, a file or a folder name
// (output path, title, curve labels) travels as an argument of `gnuplot -c SCRIPT ARG...`
// (the script reads it as the string variable ARGn, which gnuplot never evaluates), and
// gnuplot is started with execvp, not through a shell. It draws into a private temporary
// folder, and the picture is handed back only when gnuplot succeeded.
#pragma once

#include <string>
#include <vector>

#include "bpql/support/status.hpp"

namespace bpql::cli {

/// The gnuplot terminal for an output file name, from its extension: .png (pngcairo),
/// .svg, .pdf (pdfcairo). InvalidArgument naming `option` for anything else.
[[nodiscard]] Status GnuplotTerminalFor(const std::string& path, const std::string& option, std::string* terminal);

/// Curve labels joined for a script that splits them (see `kGnuplotSplitLabels`): each
/// label made printable (control characters escaped), so the separator cannot occur in one.
std::string JoinGnuplotLabels(const std::vector<std::string>& labels);

/// A script fragment that splits ARG3 (labels joined by JoinGnuplotLabels) into the gnuplot
/// array LABEL[1..count]; `count` is written into the script as a number.
std::string GnuplotSplitLabels(std::size_t count);

/// The x axis's ticks for steps 0..max_step, as a script fragment `set xtics (...)` of numbers
/// and labels made here (no user text): 0, then 4 to 10 ticks at a round spacing (1, 2 or 5 times a
/// power of ten) with labels in engineering notation (500, 1.5k, 2M) that are distinct at every
/// run length, unlike gnuplot's '%.0s%c' (which writes 1k 2k 2k 2k 3k for steps to 4k).
std::string StepTics(long max_step);

/// The labels of StepTics (for its tests): the tick at steps 0, spacing, 2 spacing, ...
std::vector<std::string> StepTicLabels(long max_step, long* spacing);

/// Runs gnuplot on `script`, which must be built from constants (and GnuplotTerminalFor's
/// terminal) only, must `set output OUTPUT`, and may read ARG2..ARG9 = `args[0..7]` as
/// strings. `data`, when not empty, is written to a file of gnuplot's private folder whose
/// name the script reads as the string DATA (`plot DATA index 0 using 1:2`; then at most 7
/// args): numbers reach gnuplot as a data file, never as script text. Returns the picture's
/// bytes in `picture` (the caller stages them with its other outputs); IoError with gnuplot's
/// first error line, naming `out_path`, on failure.
[[nodiscard]] Status RunGnuplot(const std::string& script, const std::vector<std::string>& args,
                                const std::string& out_path, std::string* picture, const std::string& data = "");

}  // namespace bpql::cli
