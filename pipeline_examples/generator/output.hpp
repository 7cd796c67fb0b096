#pragma once
#include <string>

#include "art.hpp"
#include "dyntex/core/status.hpp"

namespace dyntex::examples {

/// Writes every file of one example under <root>/<ex.name>/ (each atomically).
Status write_example(const Example& ex, const std::string& root);

}  // namespace dyntex::examples
