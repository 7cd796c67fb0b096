// dyntex init
#include "command.hpp"

namespace dyntex::tool {

void add_init_command(CLI::App& app, GlobalOptions& g) {
    auto* cmd = app.add_subcommand("init", "(not built yet)");
    cmd->callback([&g] {
        (void)g;
        exit_status() = report(Error{"", "", "dyntex init is not built yet", 1});
    });
}

}  // namespace dyntex::tool
