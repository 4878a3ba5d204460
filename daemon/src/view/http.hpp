#pragma once
// The little HTTP/1.1 that teleopctl view speaks (POSIX sockets, no library): one request per
// connection (every reply says Connection: close), a request line and headers of at most
// kMaxHead bytes, a body only with Content-Length (at most kMaxBody). Pure functions: the
// server (view_server.cpp) owns the sockets.
#include <cstddef>
#include <map>
#include <optional>
#include <string>
#include <string_view>

namespace teleop::view {

inline constexpr std::size_t kMaxHead = 16 * 1024;
inline constexpr std::size_t kMaxBody = 4 * 1024;

struct Request {
  std::string method;  // GET, POST, ...
  std::string path;    // without the query
  std::string query;   // after '?', raw
  std::map<std::string, std::string, std::less<>> headers;  // names in lower case
  std::string body;
  [[nodiscard]] std::string_view header(std::string_view name) const;  // "" when absent
};

// What parse_request made of the bytes so far: a complete request, not yet complete (read more),
// or an error with the status to answer and a message saying what was wrong and what is expected.
struct Parsed {
  enum class Kind { complete, incomplete, error } kind = Kind::incomplete;
  Request request;
  int status = 0;
  std::string error;
};
[[nodiscard]] Parsed parse_request(std::string_view bytes);

// application/x-www-form-urlencoded (a body or a query): name -> value, '+' and %XX decoded.
// nullopt on a bad %-escape.
[[nodiscard]] std::optional<std::map<std::string, std::string, std::less<>>> parse_form(std::string_view text);

[[nodiscard]] std::string_view reason(int status);
// A whole response with the headers every reply of the view carries (Content-Security-Policy
// default-src 'self': the page may load nothing from elsewhere; nosniff; no-store).
[[nodiscard]] std::string response(int status, std::string_view content_type, std::string_view body);
// A JSON error body {"ok":false,"error":...} with its status.
[[nodiscard]] std::string error_response(int status, std::string_view message);
// The head of a text/event-stream reply (the body follows as the stream's events).
[[nodiscard]] std::string event_stream_head();

// The Content-Type of a file the view serves, by its extension; "" for one it does not serve.
[[nodiscard]] std::string_view content_type_of(std::string_view path);

}  // namespace teleop::view
