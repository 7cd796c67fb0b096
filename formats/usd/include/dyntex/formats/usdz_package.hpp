#pragma once
// USDZ package writer: an uncompressed ("stored") zip archive whose every file's data starts at
// a multiple of 64 bytes from the start of the archive, as the USDZ specification demands (so a
// reader can map the files in place). The first file added must be the root layer (.usda).
//
// Hand-written, not libzip: libzip chooses where file data lands and cannot pad the local
// header's extra field to put it on a 64-byte boundary; a stored zip is a few headers around the
// bytes. CRC-32 comes from zlib. No zip64: a package is limited to 4 GiB (an error beyond).
#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>
#include <vector>

#include "dyntex/core/status.hpp"

namespace dyntex {

inline constexpr std::uint32_t kUsdzAlignment = 64;  ///< bytes

class UsdzWriter {
public:
    UsdzWriter() = default;
    UsdzWriter(const UsdzWriter&) = delete;
    UsdzWriter& operator=(const UsdzWriter&) = delete;
    ~UsdzWriter();  ///< closes and removes an unfinished archive

    /// Creates the archive at `path` (a temporary name: the caller renames it when finished).
    /// Errors name `reported` (the package it becomes; default `path`) and say what failed.
    Status open(const std::string& path, const std::string& reported = "");
    /// Starts a file entry named `name` (relative path inside the package, '/' separated).
    Status begin_file(const std::string& name);
    /// Appends bytes to the file begun last.
    Status append(std::string_view bytes);
    /// Ends the current file: its CRC and sizes are written back into its local header.
    Status end_file();
    /// A whole file at once.
    Status add_file(const std::string& name, std::string_view bytes);
    /// Writes the central directory and closes the archive.
    Status finish();

    /// Offsets of the files' data (for tests; each a multiple of kUsdzAlignment).
    struct Entry {
        std::string name;
        std::uint64_t header_offset = 0;
        std::uint64_t data_offset = 0;
        std::uint64_t size = 0;
        std::uint32_t crc = 0;
    };
    const std::vector<Entry>& entries() const { return entries_; }

private:
    /// Closes and removes the archive; the error at `where` (an entry, or "") says `problem`, or
    /// else that the temporary could not be written and why (errno).
    Status fail(const std::string& where, const std::string& problem = "");
    Status put(const void* data, std::size_t n);

    std::FILE* f_ = nullptr;
    std::string path_, reported_;
    std::uint64_t offset_ = 0;
    bool in_file_ = false;
    std::vector<Entry> entries_;
};

}  // namespace dyntex
