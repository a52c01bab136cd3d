// The `cofs` command-line tool: parses arguments, sets up the runtime and dispatches to
// the subcommand registered in apps/cofs/cmd_*.cpp. Exit codes: 0 ok, 1 internal or
// environment error, 2 bad input or usage (the message names the offending value).
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cstring>
#include <map>

#include "command.h"
#include "core/error.h"
#include "runtime/runtime.h"

namespace cofs::cli {

std::vector<Command>& commands() {
  static std::vector<Command> list;
  return list;
}

const CLI::Validator& non_negative() {
  static const CLI::Validator v(
      [](std::string& s) {
        return s.find('-') == std::string::npos ? std::string() : "must be >= 0, got " + s;
      },
      "UINT");
  return v;
}

GlobalOptions& global_options() {
  static GlobalOptions g;
  return g;
}

// `arg` as a POSIX shell reads it back: as is when it holds only safe characters, else in
// single quotes (a quote inside as '\'').
std::string shell_quote(const std::string& arg) {
  const bool safe = !arg.empty() && std::all_of(arg.begin(), arg.end(), [](unsigned char c) {
    return std::isalnum(c) || std::strchr("_./=:,+-@%", c) != nullptr;
  });
  if (safe) return arg;
  std::string q = "'";
  for (char c : arg) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

}  // namespace cofs::cli

int main(int argc, char** argv) {
  using namespace cofs;
  spdlog::set_default_logger(spdlog::stderr_color_mt("cofs"));
  spdlog::set_pattern("[%H:%M:%S] %^%l%$ %v");

  CLI::App app{
      "cofs: controllable furniture layout synthesis (COFS) -- synthesize, train, "
      "sample, evaluate"};
  app.require_subcommand(1);
  auto& g = cli::global_options();
  g.command_line = "cofs";
  for (int i = 1; i < argc; ++i) g.command_line += " " + cli::shell_quote(argv[i]);
  app.add_option("--threads", g.threads, "CPU threads for torch (0 = all cores)")
      ->capture_default_str();
  app.add_flag("--int8", g.int8,
               "sampling: linear layers on 8-bit weights and activations (dynamic quantisation; "
               "faster one-row decoding on AVX2 CPUs, about 1% error per product)");
  app.add_option("--log-level", g.log_level, "trace, debug, info, warn, error")
      ->capture_default_str();

  auto& cmds = cli::commands();
  std::sort(cmds.begin(), cmds.end(), [](const auto& a, const auto& b) { return a.name < b.name; });
  std::map<CLI::App*, cli::Runner> runners;
  for (auto& c : cmds) {
    CLI::App* sub = app.add_subcommand(c.name, c.description);
    runners[sub] = c.setup(*sub);
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  spdlog::set_level(spdlog::level::from_str(g.log_level));
  try {
    RuntimeConfig rc;
    rc.threads = g.threads;
    rc.int8 = g.int8;
    runtime_init(rc);  // logs the BLAS in use
    for (auto& [sub, run] : runners) {
      if (sub->parsed()) return run();
    }
  } catch (const InputError& e) {
    spdlog::error("{}", e.what());
    return 2;
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
  return 0;
}
