// Subcommand registry of the `cofs` executable. Each apps/cofs/cmd_<name>.cpp registers
// itself with COFS_COMMAND; main.cpp builds the CLI11 app from the registry, so adding a
// subcommand needs no edit elsewhere. A command's setup adds its options to the
// subcommand and returns the function that runs it (returning the exit code).
#pragma once

#include <CLI/CLI.hpp>

#include <functional>
#include <string>
#include <vector>

namespace cofs::cli {

using Runner = std::function<int()>;
using Setup = std::function<Runner(CLI::App&)>;

struct Command {
  std::string name;
  std::string description;
  Setup setup;
};

std::vector<Command>& commands();

struct Registrar {
  Registrar(std::string name, std::string description, Setup setup) {
    commands().push_back({std::move(name), std::move(description), std::move(setup)});
  }
};

// Options shared by every command (set by main before the runner is called).
struct GlobalOptions {
  int threads = 0;    // 0 = all cores
  bool int8 = false;  // --int8: 8-bit linear layers for sampling (RuntimeConfig::int8)
  std::string log_level = "info";
  // The command as typed: "cofs" and every argument after it, shell-quoted where needed (set
  // by main before parsing; train's command.txt, strip's derived_by and evaluate's report).
  std::string command_line;
};
GlobalOptions& global_options();

// CLI11 reads "-1" into an unsigned option as 2^64 - 1; this check refuses a sign (every
// --seed uses it).
const CLI::Validator& non_negative();

}  // namespace cofs::cli

#define COFS_CONCAT_INNER(a, b) a##b
#define COFS_CONCAT(a, b) COFS_CONCAT_INNER(a, b)
// Variadic so that commas inside the setup lambda's braces need no extra parentheses.
#define COFS_COMMAND(name, description, ...) \
  static ::cofs::cli::Registrar COFS_CONCAT(cofs_command_, __LINE__)(name, description, __VA_ARGS__)
