#pragma once
#include <string>

#include "art.hpp"
#include "dyntex/core/status.hpp"

namespace dyntex::examples {

/// Writes every file of one example under <root>/<ex.name>/ (each atomically). Existing
/// *.shot.json files are kept unless `overwrite_shots`.
Status write_example(const Example& ex, const std::string& root, bool overwrite_shots);

}  // namespace dyntex::examples
