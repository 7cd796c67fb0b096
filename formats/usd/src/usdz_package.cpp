#include "dyntex/formats/usdz_package.hpp"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <limits>
#include <zlib.h>

namespace dyntex {
namespace {

// Zip (PKWARE APPNOTE 6.3) little-endian header fields.
void le16(std::string& b, std::uint32_t v) { b += static_cast<char>(v & 0xff); b += static_cast<char>((v >> 8) & 0xff); }
void le32(std::string& b, std::uint32_t v) { le16(b, v & 0xffff); le16(b, v >> 16); }

constexpr std::uint32_t kLocalSig = 0x04034b50, kCentralSig = 0x02014b50, kEndSig = 0x06054b50;
constexpr std::uint32_t kVersion = 10;      // 1.0: stored files, no features needed
constexpr std::uint32_t kDosDate = 0x0021;  // 1980-01-01: fixed, so the same inputs give the same bytes
constexpr std::uint32_t kPadId = 0x1986;    // extra-field id of the padding (the one Pixar's usdzip uses)
constexpr std::uint64_t kMax32 = std::numeric_limits<std::uint32_t>::max();

}  // namespace

UsdzWriter::~UsdzWriter() {
    if (f_) {
        std::fclose(f_);
        std::remove(path_.c_str());
    }
}

Status UsdzWriter::fail(const std::string& where, const std::string& problem) {
    const std::string why = errno ? std::strerror(errno) : "write failed";
    if (f_) std::fclose(f_);
    f_ = nullptr;
    std::remove(path_.c_str());
    return Error{reported_, where, problem.empty() ? "cannot write " + path_ + ": " + why : problem};
}

Status UsdzWriter::put(const void* data, std::size_t n) {
    if (n && std::fwrite(data, 1, n, f_) != n) return fail("");
    offset_ += n;
    return {};
}

Status UsdzWriter::open(const std::string& path, const std::string& reported) {
    path_ = path;
    reported_ = reported.empty() ? path : reported;
    errno = 0;
    f_ = std::fopen(path.c_str(), "wb");
    if (!f_) return Error{reported_, "", "cannot create " + path + ": " + std::strerror(errno)};
    offset_ = 0;
    entries_.clear();
    return {};
}

Status UsdzWriter::begin_file(const std::string& name) {
    if (!f_ || in_file_) return Error{reported_, name, "usdz: begin_file out of order"};
    Entry e;
    e.name = name;
    e.header_offset = offset_;
    // Data starts after the 30-byte header, the name and the extra field; the extra field (a
    // padding record: id, size, zeros; at least 4 bytes when present) puts it on a 64-byte boundary.
    const std::uint64_t bare = offset_ + 30 + name.size();
    std::uint64_t pad = (kUsdzAlignment - bare % kUsdzAlignment) % kUsdzAlignment;
    if (pad != 0 && pad < 4) pad += kUsdzAlignment;
    std::string h;
    le32(h, kLocalSig);
    le16(h, kVersion);
    le16(h, 0);  // flags
    le16(h, 0);  // method: stored
    le16(h, 0);  // time
    le16(h, kDosDate);
    le32(h, 0);  // crc, sizes: written back by end_file
    le32(h, 0);
    le32(h, 0);
    le16(h, static_cast<std::uint32_t>(name.size()));
    le16(h, static_cast<std::uint32_t>(pad));
    h += name;
    if (pad) {
        le16(h, kPadId);
        le16(h, static_cast<std::uint32_t>(pad - 4));
        h.append(pad - 4, '\0');
    }
    if (Status st = put(h.data(), h.size()); !st) return st;
    e.data_offset = offset_;
    entries_.push_back(std::move(e));
    in_file_ = true;
    return {};
}

Status UsdzWriter::append(std::string_view bytes) {
    if (!in_file_) return Error{reported_, "", "usdz: append outside a file"};
    Entry& e = entries_.back();
    // zlib's crc32 takes uInt lengths: feed large pieces in 1 GiB steps.
    for (std::size_t done = 0; done < bytes.size();) {
        const std::size_t n = std::min<std::size_t>(bytes.size() - done, std::size_t{1} << 30);
        e.crc = static_cast<std::uint32_t>(crc32(e.crc, reinterpret_cast<const Bytef*>(bytes.data() + done), static_cast<uInt>(n)));
        done += n;
    }
    e.size += bytes.size();
    if (e.size > kMax32) return fail(e.name, "larger than 4 GiB (zip64 is not written)");
    return put(bytes.data(), bytes.size());
}

Status UsdzWriter::end_file() {
    if (!in_file_) return Error{reported_, "", "usdz: end_file outside a file"};
    in_file_ = false;
    const Entry& e = entries_.back();
    std::string b;
    le32(b, e.crc);
    le32(b, static_cast<std::uint32_t>(e.size));
    le32(b, static_cast<std::uint32_t>(e.size));
    if (std::fseek(f_, static_cast<long>(e.header_offset + 14), SEEK_SET) != 0) return fail(e.name);
    if (std::fwrite(b.data(), 1, b.size(), f_) != b.size()) return fail(e.name);
    if (std::fseek(f_, 0, SEEK_END) != 0) return fail(e.name);
    return {};
}

Status UsdzWriter::add_file(const std::string& name, std::string_view bytes) {
    if (Status st = begin_file(name); !st) return st;
    if (Status st = append(bytes); !st) return st;
    return end_file();
}

Status UsdzWriter::finish() {
    if (!f_ || in_file_) return Error{reported_, "", "usdz: finish out of order"};
    const std::uint64_t cd_offset = offset_;
    std::string cd;
    for (const Entry& e : entries_) {
        if (e.header_offset > kMax32) return fail(e.name, "beyond 4 GiB (zip64 is not written)");
        le32(cd, kCentralSig);
        le16(cd, kVersion);  // made by: MS-DOS attributes, spec 1.0
        le16(cd, kVersion);
        le16(cd, 0);
        le16(cd, 0);
        le16(cd, 0);
        le16(cd, kDosDate);
        le32(cd, e.crc);
        le32(cd, static_cast<std::uint32_t>(e.size));
        le32(cd, static_cast<std::uint32_t>(e.size));
        le16(cd, static_cast<std::uint32_t>(e.name.size()));
        le16(cd, 0);  // extra
        le16(cd, 0);  // comment
        le16(cd, 0);  // disk
        le16(cd, 0);  // internal attributes
        le32(cd, 0);  // external attributes
        le32(cd, static_cast<std::uint32_t>(e.header_offset));
        cd += e.name;
    }
    if (entries_.size() > 0xffff || cd_offset > kMax32) return fail("", "too many files or too large for a zip without zip64");
    std::string end;
    le32(end, kEndSig);
    le16(end, 0);
    le16(end, 0);
    le16(end, static_cast<std::uint32_t>(entries_.size()));
    le16(end, static_cast<std::uint32_t>(entries_.size()));
    le32(end, static_cast<std::uint32_t>(cd.size()));
    le32(end, static_cast<std::uint32_t>(cd_offset));
    le16(end, 0);
    if (Status st = put(cd.data(), cd.size()); !st) return st;
    if (Status st = put(end.data(), end.size()); !st) return st;
    const bool ok = std::fclose(f_) == 0;
    f_ = nullptr;
    if (!ok) {
        const std::string why = std::strerror(errno);
        std::remove(path_.c_str());
        return Error{reported_, "", "cannot write " + path_ + ": " + why};
    }
    return {};
}

}  // namespace dyntex
