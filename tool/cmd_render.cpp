// dyntex render
#include "command.hpp"

namespace dyntex::tool {

void add_render_command(CLI::App& app, GlobalOptions& g) {
    auto* cmd = app.add_subcommand("render", "(not built yet)");
    cmd->callback([&g] {
        (void)g;
        exit_status() = report(Error{"", "", "dyntex render is not built yet", 1});
    });
}

}  // namespace dyntex::tool
