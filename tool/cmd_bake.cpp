// dyntex bake
#include "command.hpp"

namespace dyntex::tool {

void add_bake_command(CLI::App& app, GlobalOptions& g) {
    auto* cmd = app.add_subcommand("bake", "(not built yet)");
    cmd->callback([&g] {
        (void)g;
        exit_status() = report(Error{"", "", "dyntex bake is not built yet", 1});
    });
}

}  // namespace dyntex::tool
