#pragma once
// Nothing half-written under a final name: outputs are written to a temporary name beside the
// target and renamed over it when complete (rename(2) is atomic within a file system).
#include <string>
#include <string_view>
#include <vector>

#include "dyntex/core/status.hpp"

namespace dyntex {

/// A temporary path beside `final_path` ("<dir>/.<name>.tmp-<host>-<pid>-<n><ext>"), unique per
/// call and across machines writing into one shared folder, with the same extension so that
/// writers that pick a format by extension still work.
std::string temporary_path_for(const std::string& final_path);

/// Renames `tmp` to `final_path`, creating the parent folder first; removes `tmp` on failure.
Status commit_temporary(const std::string& tmp, const std::string& final_path);

/// Writes bytes to `final_path` through a temporary file.
Status write_file_atomic(const std::string& final_path, std::string_view bytes);

/// An output of several files (a .usda or .gltf beside its textures) written as one: each file
/// into a private folder beside the target (named by temporary_path_for(), so that
/// remove_stale_temporaries() knows it), then renamed into place together, the file that refers
/// to the others last. Until commit() nothing is under a final name; a failed write or a
/// commit() that is never reached leaves nothing behind (the destructor removes the folder).
class TemporaryFileSet {
public:
    /// The set whose files go beside `final_path` (its folder is created).
    static Result<TemporaryFileSet> beside(const std::string& final_path);
    TemporaryFileSet(TemporaryFileSet&& o) noexcept;
    TemporaryFileSet& operator=(TemporaryFileSet&&) = delete;
    TemporaryFileSet(const TemporaryFileSet&) = delete;
    ~TemporaryFileSet();
    /// Where to write file `name` (a plain file name) of the set.
    [[nodiscard]] std::string path_of(const std::string& name) const;
    /// Writes the bytes as file `name`.
    Status write(const std::string& name, std::string_view bytes) const;
    /// Renames the files, in this order, to their final names beside the target.
    Status commit(const std::vector<std::string>& names);

private:
    TemporaryFileSet(std::string dir, std::string target_dir) : dir_(std::move(dir)), target_dir_(std::move(target_dir)) {}
    std::string dir_, target_dir_;
};

/// Removes the temporaries of `final_path` that an interrupted writer left behind: the files
/// (and TemporaryFileSet folders) temporary_path_for() names beside it whose process on this
/// machine is gone (a live writer's, and every other machine's, are kept).
/// Returns how many it removed.
int remove_stale_temporaries(const std::string& final_path);

/// Removes every temporary this process has named and not renamed into place (its unfinished
/// outputs), as a command that is interrupted (Ctrl-C, a farm's SIGTERM) does before it exits.
/// Returns how many there were. For a process about to exit: no temporary can be named after it
/// (temporary_path_for() waits for ever).
int remove_live_temporaries();

/// A path's extension in lower case (".GLB" -> ".glb"): output kinds are chosen by it, whatever
/// the case a user typed.
std::string lower_extension(const std::string& path);

/// Creates the folder (and parents) of a file path.
Status make_parent_dirs(const std::string& path);

}  // namespace dyntex
