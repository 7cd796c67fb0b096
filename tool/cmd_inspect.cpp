// dyntex inspect
#include "command.hpp"

namespace dyntex::tool {

void add_inspect_command(CLI::App& app, GlobalOptions& g) {
    auto* cmd = app.add_subcommand("inspect", "(not built yet)");
    cmd->callback([&g] {
        (void)g;
        exit_status() = report(Error{"", "", "dyntex inspect is not built yet", 1});
    });
}

}  // namespace dyntex::tool
