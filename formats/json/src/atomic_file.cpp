#include "dyntex/formats/atomic_file.hpp"

#include <signal.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <cstring>

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <set>
#include <string_view>

namespace fs = std::filesystem;

namespace dyntex {

namespace {

// This machine's name as it goes into a temporary's name: letters, digits, '.' and '_' kept,
// anything else (a '-' too, which separates the name's fields) made '_'. Plates on shared
// storage are written by many machines; their process ids say nothing here.
const std::string& host_tag() {
    static const std::string tag = [] {
        char buf[256] = {};
        if (gethostname(buf, sizeof buf - 1) != 0 || buf[0] == 0) return std::string("localhost");
        std::string t(buf);
        for (char& c : t)
            if (!std::isalnum(static_cast<unsigned char>(c)) && c != '.' && c != '_') c = '_';
        return t;
    }();
    return tag;
}

// Every temporary this process has named and not yet renamed into place, for
// remove_live_temporaries() (a path already removed or renamed is a no-op there).
struct LiveTemporaries {
    std::mutex mutex;
    std::set<std::string> paths;
};
LiveTemporaries& live() {
    static LiveTemporaries l;
    return l;
}
void forget(const std::string& path) {
    LiveTemporaries& l = live();
    const std::lock_guard<std::mutex> lock(l.mutex);
    l.paths.erase(path);
}

// Writes the bytes into file `path`; an error names `final_path` (what the file becomes) and the
// system's reason.
Status write_bytes(const std::string& path, const std::string& final_path, std::string_view bytes) {
    std::FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) return Error{final_path, "", "cannot create " + path + ": " + std::strerror(errno)};
    const bool wrote = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
    const int write_errno = errno;
    if (std::fclose(f) != 0 || !wrote)
        return Error{final_path, "", std::string("write failed: ") + std::strerror(wrote ? errno : write_errno)};
    return {};
}

bool all_digits(std::string_view s) {
    return !s.empty() && s.find_first_not_of("0123456789") == std::string_view::npos;
}

}  // namespace

std::string temporary_path_for(const std::string& final_path) {
    static std::atomic<unsigned> counter{0};
    const fs::path p(final_path);
    const std::string name = "." + p.stem().string() + ".tmp-" + host_tag() + "-" + std::to_string(getpid()) + "-" +
                             std::to_string(counter++) + p.extension().string();
    std::string tmp = (p.parent_path() / name).string();
    LiveTemporaries& l = live();
    const std::lock_guard<std::mutex> lock(l.mutex);
    l.paths.insert(tmp);
    return tmp;
}

int remove_live_temporaries() {
    LiveTemporaries& l = live();
    // Kept locked: the process is exiting, and a worker must not name a new temporary after this.
    l.mutex.lock();
    int removed = 0;
    for (const std::string& p : l.paths) {
        std::error_code ec;
        if (fs::remove_all(p, ec) > 0 && !ec) ++removed;
    }
    l.paths.clear();
    return removed;
}

int remove_stale_temporaries(const std::string& final_path) {
    const fs::path p(final_path);
    const fs::path dir = p.parent_path().empty() ? fs::path(".") : p.parent_path();
    const std::string prefix = "." + p.stem().string() + ".tmp-", ext = p.extension().string();
    std::error_code ec;
    int removed = 0;
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string name = it->path().filename().string();
        if (name.size() <= prefix.size() + ext.size() || name.compare(0, prefix.size(), prefix) != 0 ||
            name.compare(name.size() - ext.size(), ext.size(), ext) != 0)
            continue;
        // "<host>-<pid>-<n>" between the prefix and the extension ("<pid>-<n>" before the host
        // was in it). Only this machine's can be judged: another's pid means nothing here, and
        // its writer may be running (two farm machines rendering into one folder).
        const std::string_view mid(name.data() + prefix.size(), name.size() - prefix.size() - ext.size());
        const std::size_t last = mid.rfind('-');
        if (last == std::string_view::npos || !all_digits(mid.substr(last + 1))) continue;
        const std::string_view rest = mid.substr(0, last);
        const std::size_t pid_at = rest.rfind('-');
        const std::string_view pid_s = pid_at == std::string_view::npos ? rest : rest.substr(pid_at + 1);
        const std::string_view host = pid_at == std::string_view::npos ? std::string_view() : rest.substr(0, pid_at);
        if (!all_digits(pid_s) || (pid_at != std::string_view::npos && host != host_tag())) continue;
        const long pid = std::strtol(std::string(pid_s).c_str(), nullptr, 10);
        if (pid <= 0 || pid == getpid()) continue;
        if (::kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH) continue;  // alive (or not ours to judge)
        std::error_code rm;
        if (fs::remove_all(it->path(), rm) > 0 && !rm) ++removed;
    }
    return removed;
}

std::string lower_extension(const std::string& path) {
    std::string ext = fs::path(path).extension().string();
    for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return ext;
}

Status make_parent_dirs(const std::string& path) {
    const fs::path parent = fs::path(path).parent_path();
    if (parent.empty()) return {};
    std::error_code ec;
    fs::create_directories(parent, ec);
    if (ec) return Error{parent.string(), "", "cannot create folder: " + ec.message()};
    return {};
}

Status commit_temporary(const std::string& tmp, const std::string& final_path) {
    if (Status s = make_parent_dirs(final_path); !s) {
        std::remove(tmp.c_str());
        return s;
    }
    std::error_code ec;
    fs::rename(tmp, final_path, ec);
    if (ec) std::remove(tmp.c_str());
    forget(tmp);
    if (ec) return Error{final_path, "", "cannot rename the finished temporary file into place: " + ec.message()};
    return {};
}

Status write_file_atomic(const std::string& final_path, std::string_view bytes) {
    if (Status s = make_parent_dirs(final_path); !s) return s;
    const std::string tmp = temporary_path_for(final_path);
    if (Status st = write_bytes(tmp, final_path, bytes); !st) {
        std::remove(tmp.c_str());
        forget(tmp);
        return st;
    }
    return commit_temporary(tmp, final_path);
}

Result<TemporaryFileSet> TemporaryFileSet::beside(const std::string& final_path) {
    if (Status s = make_parent_dirs(final_path); !s) return s.error();
    std::string dir = temporary_path_for(final_path);
    std::error_code ec;
    fs::create_directory(dir, ec);
    if (ec) return Error{final_path, "", "cannot create the temporary folder " + dir + ": " + ec.message()};
    return TemporaryFileSet(std::move(dir), fs::path(final_path).parent_path().string());
}

TemporaryFileSet::TemporaryFileSet(TemporaryFileSet&& o) noexcept
    : dir_(std::move(o.dir_)), target_dir_(std::move(o.target_dir_)) {
    o.dir_.clear();
}

TemporaryFileSet::~TemporaryFileSet() {
    if (dir_.empty()) return;
    std::error_code ec;
    fs::remove_all(dir_, ec);
    forget(dir_);
}

std::string TemporaryFileSet::path_of(const std::string& name) const { return (fs::path(dir_) / name).string(); }

Status TemporaryFileSet::write(const std::string& name, std::string_view bytes) const {
    return write_bytes(path_of(name), (fs::path(target_dir_) / name).string(), bytes);
}

Status TemporaryFileSet::commit(const std::vector<std::string>& names) {
    // A file of the set already under its final name is first moved into the private folder (the
    // same file system, so a rename), and back if a later rename fails: a commit that fails (a
    // target that is a folder, a file system that refuses) leaves the earlier set whole, not part
    // old and part new. (A crash between two renames still leaves them mixed; the motion's
    // CRC-32 then refuses the sidecar it does not match.) After a commit the old files go with
    // the folder.
    struct Done {
        fs::path to, kept;  // kept: the file it replaced, in dir_ ("" when there was none)
    };
    std::vector<Done> done;
    auto undo = [&] {
        for (auto it = done.rbegin(); it != done.rend(); ++it) {
            std::error_code ec;
            if (it->kept.empty()) fs::remove(it->to, ec);
            else fs::rename(it->kept, it->to, ec);
        }
    };
    for (std::size_t i = 0; i < names.size(); ++i) {
        const fs::path to = fs::path(target_dir_) / names[i];
        std::error_code ec;
        Done d{to, {}};
        const fs::file_status st = fs::symlink_status(to, ec);
        if (fs::is_regular_file(st) || fs::is_symlink(st)) {
            d.kept = fs::path(dir_) / (".dyntex-replaced-" + std::to_string(i));
            fs::rename(to, d.kept, ec);
            if (ec) {
                undo();
                return Error{to.string(), "", "cannot move the file it replaces aside: " + ec.message() + " (nothing was replaced)"};
            }
        }
        fs::rename(path_of(names[i]), to, ec);
        if (ec) {
            std::error_code back;
            if (!d.kept.empty()) fs::rename(d.kept, to, back);
            undo();
            return Error{to.string(), "", "cannot rename the finished temporary file into place: " + ec.message() +
                                              (done.empty() ? "" : " (the files renamed before it are back as they were)")};
        }
        done.push_back(std::move(d));
    }
    return {};
}

}  // namespace dyntex
