// dyntex wind
#include "command.hpp"

namespace dyntex::tool {

void add_wind_command(CLI::App& app, GlobalOptions& g) {
    auto* cmd = app.add_subcommand("wind", "(not built yet)");
    cmd->callback([&g] {
        (void)g;
        exit_status() = report(Error{"", "", "dyntex wind is not built yet", 1});
    });
}

}  // namespace dyntex::tool
