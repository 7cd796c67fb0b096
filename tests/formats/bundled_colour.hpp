#pragma once
// The bundled OCIO config, loaded once for a test executable, with $OCIO unset so the lookup
// order cannot pick up a user's config.
#include <gtest/gtest.h>

#include <cstdlib>

#include "dyntex/formats/colour.hpp"

namespace dyntex::test {

inline const ColourConfig& bundled_colour_config() {
    static ColourConfig c = [] {
        unsetenv("OCIO");
        auto r = ColourConfig::load("");
        EXPECT_TRUE(r.is_ok()) << r.error().to_string();
        return r.value();
    }();
    return c;
}

}  // namespace dyntex::test
