// dyntex run
#include "command.hpp"

namespace dyntex::tool {

void add_run_command(CLI::App& app, GlobalOptions& g) {
    auto* cmd = app.add_subcommand("run", "(not built yet)");
    cmd->callback([&g] {
        (void)g;
        exit_status() = report(Error{"", "", "dyntex run is not built yet", 1});
    });
}

}  // namespace dyntex::tool
