// dyntex export
#include "command.hpp"

namespace dyntex::tool {

void add_export_command(CLI::App& app, GlobalOptions& g) {
    auto* cmd = app.add_subcommand("export", "(not built yet)");
    cmd->callback([&g] {
        (void)g;
        exit_status() = report(Error{"", "", "dyntex export is not built yet", 1});
    });
}

}  // namespace dyntex::tool
