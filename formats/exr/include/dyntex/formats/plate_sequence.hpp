#pragma once
// A sequence of plates as a delivery or a farm left it: which frames are there, complete and
// readable, and whether they are of one render and one layout (`dyntex check`). It needs no
// shot: what a plate must be is what the sequence's first good plate is.
#include <optional>
#include <string>
#include <vector>

#include "dyntex/formats/plate_writer.hpp"

namespace dyntex {

/// The frames whose plate exists under a frame pattern ("plates/shot.####.exr", "%04d"), sorted:
/// the files in the pattern's folder that expand_frame_pattern() gives for some frame exactly
/// (so hidden temporaries and other paddings are not counted).
std::vector<int> find_plate_frames(const std::string& pattern);

struct PlateSequenceReport {
    std::string pattern;
    std::vector<int> frames;  ///< the frames checked, in order
    int present = 0;          ///< of them, how many have a file
    /// The first readable plate, which the others are compared with.
    std::optional<PlateInfo> reference;
    int reference_frame = 0;
    struct Problem {
        int frame = 0;
        std::string path;
        std::string what;  ///< "missing", "damaged: ...", "made by another render ..."
    };
    std::vector<Problem> problems;  ///< in frame order, at most one a frame
};

/// Checks the plates of `frames` under `pattern` (none given: from the first to the last frame on
/// disk, at the step they keep, so a frame missing between them is found). A plate is a problem
/// when it is missing; when OpenEXR cannot read it or a part lacks chunks (with `read_pixels`,
/// also when a chunk does not decode); when its dyntex:frame is not its file's frame; when its size, parts,
/// channels, composite data window, codec, colour space, frame rate, motion blur or ID mattes differ from the
/// reference plate's; or when another render made it (its dyntex:renderKey differs: plates of an
/// old bake or of other options mixed into the sequence). `threads` plates are read at once; the
/// report does not depend on it.
PlateSequenceReport check_plate_sequence(const std::string& pattern, const std::optional<std::vector<int>>& frames,
                                         bool read_pixels = true, int threads = 1);

}  // namespace dyntex
