#include "bounded_read.hpp"

#include <OpenImageIO/imagecache.h>
#include <OpenImageIO/imageio.h>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <poll.h>
#include <sys/wait.h>
#include <unistd.h>

namespace dyntex::detail {

namespace {

// Pipe protocol, child -> parent: a sequence of messages, each a tag byte then its payload.
//   'F' string format name | 'S' subimage header then pixel bytes | 'E' string error | 'D' done.
// Integers are native (same machine, same binary).
struct Writer {
    int fd;                       ///< pipe to the parent, or -1 to append to `sink`
    std::string* sink = nullptr;  ///< in-process decoding
    bool ok = true;
    void bytes(const void* p, std::size_t n) {
        const char* c = static_cast<const char*>(p);
        if (sink) {
            sink->append(c, n);
            return;
        }
        while (ok && n > 0) {
            const ssize_t w = ::write(fd, c, n);
            if (w < 0 && errno == EINTR) continue;
            if (w <= 0) {
                ok = false;
                return;
            }
            c += w;
            n -= static_cast<std::size_t>(w);
        }
    }
    void i32(int v) { bytes(&v, sizeof v); }
    void str(const std::string& s) {
        i32(static_cast<int>(s.size()));
        bytes(s.data(), s.size());
    }
    void tag(char t) { bytes(&t, 1); }
};

struct Reader {
    const std::string& buf;
    std::size_t pos = 0;
    bool ok = true;
    bool bytes(void* p, std::size_t n) {
        if (!ok || pos + n > buf.size()) return ok = false;
        if (n == 0) return true;  // an empty vector's data() may be null, which memcpy may not take
        std::memcpy(p, buf.data() + pos, n);
        pos += n;
        return true;
    }
    int i32() {
        int v = 0;
        bytes(&v, sizeof v);
        return v;
    }
    std::string str() {
        const int n = i32();
        if (n < 0 || pos + static_cast<std::size_t>(n) > buf.size()) {
            ok = false;
            return {};
        }
        std::string s = buf.substr(pos, static_cast<std::size_t>(n));
        pos += static_cast<std::size_t>(n);
        return s;
    }
};

std::string spec_colorspace(const OIIO::ImageSpec& spec) {
    for (const char* key : {"colorspace", "oiio:ColorSpace"}) {
        std::string v = spec.get_string_attribute(key);
        if (!v.empty()) return v;
    }
    return {};
}

void send_subimage(Writer& w, const OIIO::ImageSpec& spec, const void* pixels) {
    w.tag('S');
    w.str(spec.get_string_attribute("oiio:subimagename"));
    for (int v : {spec.x, spec.y, spec.width, spec.height, spec.full_width, spec.full_height, spec.nchannels}) w.i32(v);
    for (const auto& c : spec.channelnames) w.str(c);
    w.str(spec_colorspace(spec));
    const OIIO::ParamValue* icc = spec.find_attribute("ICCProfile");
    if (icc && icc->type().basetype == OIIO::TypeDesc::UINT8)
        w.str(std::string(static_cast<const char*>(icc->data()), icc->type().size()));
    else w.str("");
    std::string icc_name = spec.get_string_attribute("ICCProfile:profile_description");
    if (icc_name.empty()) icc_name = spec.get_string_attribute("photoshop:ICCProfile");
    w.str(icc_name);
    const bool u8 = spec.format == OIIO::TypeDesc::UINT8;
    w.i32(u8 ? 1 : 0);
    w.i32(spec.format.is_floating_point() ? 1 : 0);
    const std::size_t n = spec.image_pixels() * static_cast<std::size_t>(spec.nchannels) * (u8 ? 1 : 4);
    w.bytes(pixels, n);
}

OIIO::TypeDesc transfer_type(const OIIO::ImageSpec& spec) {
    return spec.format == OIIO::TypeDesc::UINT8 ? OIIO::TypeDesc::UINT8 : OIIO::TypeDesc::FLOAT;
}

std::size_t transfer_bytes(const OIIO::ImageSpec& spec) {
    return spec.image_pixels() * static_cast<std::size_t>(spec.nchannels) * transfer_type(spec).size();
}

/// Decodes and streams every subimage into `w`.
void decode(Writer& w, const std::string& path, bool first_only, ReadPath how) {
    if (how == ReadPath::ImageCache) {
        auto* ic = OIIO::ImageCache::create(false);
        ic->attribute("unassociatedalpha", 1);
        const OIIO::ustring file(path);
        int nsub = 0;
        if (!ic->get_image_info(file, 0, 0, OIIO::ustring("subimages"), OIIO::TypeInt, &nsub)) {
            w.tag('E');
            w.str(ic->geterror());
            return;
        }
        w.tag('F');
        w.str("cache");
        for (int s = 0; s < nsub && (!first_only || s == 0); ++s) {
            OIIO::ImageSpec spec;
            ic->get_imagespec(file, spec, s, 0);
            std::vector<unsigned char> px(transfer_bytes(spec));
            if (spec.image_pixels() > 0)
                ic->get_pixels(file, s, 0, spec.x, spec.x + spec.width, spec.y, spec.y + spec.height, 0, 1,
                               transfer_type(spec), px.data());
            send_subimage(w, spec, px.data());
        }
        w.tag('D');
        return;
    }
    OIIO::ImageSpec config;
    config.attribute("oiio:UnassociatedAlpha", 1);  // straight colour: we linearise before premultiplying
    auto in = OIIO::ImageInput::open(path, &config);
    if (!in) {
        w.tag('E');
        w.str(OIIO::geterror());
        return;
    }
    w.tag('F');
    w.str(in->format_name());
    for (int s = 0; in->seek_subimage(s, 0); ++s) {
        const OIIO::ImageSpec spec = in->spec();
        std::vector<unsigned char> px(transfer_bytes(spec));
        if (spec.image_pixels() > 0 &&
            !in->read_image(s, 0, 0, spec.nchannels, transfer_type(spec), px.data())) {
            w.tag('E');
            w.str("subimage " + std::to_string(s) + " ('" + std::string(spec.get_string_attribute("oiio:subimagename")) +
                  "'): " + in->geterror());
            return;
        }
        send_subimage(w, spec, px.data());
        if (first_only) break;
    }
    w.tag('D');
}

/// The child's whole job. Never returns.
[[noreturn]] void child_main(int fd, const std::string& path, bool first_only, ReadPath how) {
    Writer w{fd};
    OIIO::attribute("threads", 1);  // the parent's thread pool does not exist in this process
    decode(w, path, first_only, how);
    _exit(0);
}

/// OpenEXR files start with 0x762f3101.
bool is_openexr(const std::string& path) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) return false;  // a FIFO would block right here
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) return false;
    unsigned char m[4] = {0, 0, 0, 0};
    const std::size_t n = std::fread(m, 1, 4, f);
    std::fclose(f);
    return n == 4 && m[0] == 0x76 && m[1] == 0x2f && m[2] == 0x31 && m[3] == 0x01;
}

Result<RawImageFile> parse_stream(const std::string& buf, const std::string& path) {
    RawImageFile out;
    Reader r{buf};
    while (r.ok && r.pos < buf.size()) {
        char tag = 0;
        r.bytes(&tag, 1);
        if (tag == 'D') return out;
        if (tag == 'E') return Error{path, "", "OpenImageIO cannot read it: " + r.str()};
        if (tag == 'F') {
            out.format = r.str();
            continue;
        }
        if (tag != 'S') break;
        RawSubimage s;
        s.name = r.str();
        s.x = r.i32(), s.y = r.i32(), s.width = r.i32(), s.height = r.i32();
        s.full_width = r.i32(), s.full_height = r.i32();
        const int nch = r.i32();
        if (nch < 0 || nch > 1024 || s.width < 0 || s.height < 0) break;
        for (int c = 0; c < nch && r.ok; ++c) s.channels.push_back(r.str());
        s.colorspace = r.str();
        const std::string icc = r.str();
        s.icc.assign(icc.begin(), icc.end());
        s.icc_name = r.str();
        s.is_uint8 = r.i32() != 0;
        s.float_data = r.i32() != 0;
        const std::size_t n = static_cast<std::size_t>(s.width) * static_cast<std::size_t>(s.height) *
                              static_cast<std::size_t>(nch);
        if (s.is_uint8) {
            s.u8.resize(n);
            r.bytes(s.u8.data(), n);
        } else {
            s.f32.resize(n);
            r.bytes(s.f32.data(), n * 4);
        }
        out.subimages.push_back(std::move(s));
    }
    return Error{path, "", "the image reader stopped before the end of the file's data (damaged file?)"};
}

}  // namespace

Result<RawImageFile> read_image_file_bounded(const std::string& path, double timeout_s, bool first_only,
                                             ReadPath how) {
    // OpenEXR decodes through its own global thread pool; a forked child inherits the pool's
    // state but not its threads and would wait forever. EXR files are read in this process.
    if (how == ReadPath::ImageInput && is_openexr(path)) {
        std::string buf;
        Writer w{-1, &buf};
        decode(w, path, first_only, how);
        return parse_stream(buf, path);
    }
    int fds[2];
    if (::pipe(fds) != 0) return Error{path, "", std::string("cannot create a pipe: ") + std::strerror(errno)};
    const pid_t pid = ::fork();
    if (pid < 0) {
        ::close(fds[0]);
        ::close(fds[1]);
        return Error{path, "", std::string("cannot start the reader process: ") + std::strerror(errno)};
    }
    if (pid == 0) {
        // The reader stops on Ctrl-C like the command (whose threads block the signals: see
        // remove_unfinished_outputs_on_interrupt in tool/main.cpp).
        sigset_t none;
        sigemptyset(&none);
        sigprocmask(SIG_SETMASK, &none, nullptr);
        ::close(fds[0]);
        child_main(fds[1], path, first_only, how);
    }
    ::close(fds[1]);

    std::string buf;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    bool timed_out = false;
    char chunk[1 << 16];
    for (;;) {
        const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
        if (left.count() <= 0) {
            timed_out = true;
            break;
        }
        pollfd p{fds[0], POLLIN, 0};
        const int pr = ::poll(&p, 1, static_cast<int>(std::min<long long>(left.count(), 1000)));
        if (pr < 0 && errno == EINTR) continue;
        if (pr <= 0) continue;
        const ssize_t n = ::read(fds[0], chunk, sizeof chunk);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) break;  // EOF: the child is done (or died)
        buf.append(chunk, static_cast<std::size_t>(n));
    }
    ::close(fds[0]);
    int wstatus = 0;
    if (timed_out) {
        ::kill(pid, SIGKILL);
        ::waitpid(pid, &wstatus, 0);
        char secs[32];
        std::snprintf(secs, sizeof secs, "%g", timeout_s);
        return Error{path, "", std::string("reading did not finish within ") + secs +
                                   " s (OpenImageIO hangs on this file); the reader was stopped"};
    }
    while (::waitpid(pid, &wstatus, 0) < 0 && errno == EINTR) {
    }
    if (WIFSIGNALED(wstatus))
        return Error{path, "", std::string("OpenImageIO crashed reading this file (") + strsignal(WTERMSIG(wstatus)) +
                                   "); the file is probably damaged"};
    return parse_stream(buf, path);
}

}  // namespace dyntex::detail
