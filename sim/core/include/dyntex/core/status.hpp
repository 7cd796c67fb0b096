#pragma once
// Errors by value: what failed, where (file, JSON pointer, layer, frame) and why.
// Exceptions never cross a library boundary; every public function that can fail on
// bad input returns Status or Result<T>.
#include <cstdio>
#include <optional>
#include <string>
#include <utility>
#include <variant>

namespace dyntex {

struct Error {
    std::string file;     ///< file the problem is in (empty if none)
    std::string where;    ///< JSON pointer, "layer 'leaves'", "frame 1004", ... (empty if none)
    std::string message;  ///< what is wrong, in words a user understands
    int exit_code = 1;    ///< 1 bad input / failure, 2 bad command-line usage

    /// "file: where: message" with empty parts left out.
    [[nodiscard]] std::string to_string() const {
        std::string out;
        if (!file.empty()) out += file + ": ";
        if (!where.empty()) out += where + ": ";
        out += message;
        return out;
    }
};

/// A figure for a message: `digits` significant digits, "%g" style ("0.1", "12.2", "1e+15"),
/// whatever its size (std::to_string and fixed formats print 1e300 as 301 digits, 1e-9 as 0).
inline std::string figure(double v, int digits = 3) {
    char b[40];
    std::snprintf(b, sizeof b, "%.*g", digits, v);
    return b;
}

/// A count for a message with its noun in the matching number: "1 bone", "5 bones".
inline std::string count(long n, const std::string& one, const std::string& many) {
    return std::to_string(n) + " " + (n == 1 ? one : many);
}

class [[nodiscard]] Status {
public:
    Status() = default;
    Status(Error e) : error_(std::move(e)) {}  // NOLINT: implicit by design
    static Status ok() { return {}; }
    [[nodiscard]] bool is_ok() const { return !error_; }
    explicit operator bool() const { return is_ok(); }
    [[nodiscard]] const Error& error() const { return *error_; }

private:
    std::optional<Error> error_;
};

template <class T>
class [[nodiscard]] Result {
public:
    Result(T value) : v_(std::move(value)) {}  // NOLINT
    Result(Error e) : v_(std::move(e)) {}      // NOLINT
    [[nodiscard]] bool is_ok() const { return v_.index() == 0; }
    explicit operator bool() const { return is_ok(); }
    [[nodiscard]] T& value() & { return std::get<0>(v_); }
    [[nodiscard]] const T& value() const& { return std::get<0>(v_); }
    [[nodiscard]] T&& value() && { return std::get<0>(std::move(v_)); }
    T* operator->() { return &value(); }
    const T* operator->() const { return &value(); }
    T& operator*() & { return value(); }
    const T& operator*() const& { return value(); }
    [[nodiscard]] const Error& error() const { return std::get<1>(v_); }
    [[nodiscard]] Status status() const { return is_ok() ? Status{} : Status{error()}; }

private:
    std::variant<T, Error> v_;
};

}  // namespace dyntex
