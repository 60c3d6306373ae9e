// The command-line shell every splitray binary shares (CLI11): each option declared once
// with its help and its default, ranges named from the constants they come from, one-line
// errors, and an unknown option answered with the nearest known one.
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "core/scene_look.h"

namespace splitray::cli {

// An app whose help shows every option's default, in splitray's layout.
void configure(CLI::App& app);

// Parses the command line into `app`'s options. Returns false where -h/--help was given (the
// help is then written to `out`). Throws splitray::Error, in one line, on a bad command line.
bool parse(CLI::App& app, int argc, const char* const* argv, std::ostream& out);

// The nearest of `app`'s long option names to `word` (nearest_name(), core/names.h), or ""
// when none is close.
std::string nearest_option(const CLI::App& app, const std::string& word);

// Options several binaries take, each defined here once.
CLI::Option* add_size(CLI::App& app, int& width, int& height);  // --size WxH, 1..kMaxImageSide a side
CLI::Option* add_depth(CLI::App& app, int& depth);               // --depth D, 0..kMaxDepth
CLI::Option* add_threads(CLI::App& app, int& threads);           // --threads N (0: all cores)
void add_look(CLI::App& app, Look& look);                        // --lights, --up
// --curve-allow FILE...: the public keys of the only peers a CURVE server lets in; `peers`
// names them in the help ("the interact nodes", "the wall's views").
CLI::Option* add_curve_allow(CLI::App& app, std::vector<std::string>& files, const std::string& peers);

}  // namespace splitray::cli
