#include "view/http.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>

#include "teleop/json.hpp"

namespace teleop::view {
namespace {

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

Parsed fail(int status, std::string message) {
  Parsed p;
  p.kind = Parsed::Kind::error;
  p.status = status;
  p.error = std::move(message);
  return p;
}

bool token(std::string_view s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return std::isupper(static_cast<unsigned char>(c)); });
}

int hex(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

}  // namespace

std::string_view Request::header(std::string_view name) const {
  const auto it = headers.find(name);
  return it == headers.end() ? std::string_view{} : std::string_view(it->second);
}

Parsed parse_request(std::string_view bytes) {
  const auto end = bytes.find("\r\n\r\n");
  if (end == std::string_view::npos) {
    if (bytes.size() > kMaxHead) return fail(431, "request head longer than " + std::to_string(kMaxHead) + " bytes");
    return {};
  }
  if (end > kMaxHead) return fail(431, "request head longer than " + std::to_string(kMaxHead) + " bytes");
  std::string_view head = bytes.substr(0, end);
  const auto line_end = head.find("\r\n");
  const std::string_view line = head.substr(0, line_end);
  Parsed p;
  Request& r = p.request;
  // METHOD SP TARGET SP HTTP/1.x
  const auto sp1 = line.find(' ');
  const auto sp2 = sp1 == std::string_view::npos ? sp1 : line.find(' ', sp1 + 1);
  if (sp2 == std::string_view::npos || line.find(' ', sp2 + 1) != std::string_view::npos)
    return fail(400, "bad request line '" + std::string(line.substr(0, 200)) + "': expected METHOD PATH HTTP/1.1");
  r.method = std::string(line.substr(0, sp1));
  const std::string_view target = line.substr(sp1 + 1, sp2 - sp1 - 1);
  const std::string_view version = line.substr(sp2 + 1);
  if (!token(r.method)) return fail(400, "bad method '" + r.method + "': expected GET or POST");
  if (version != "HTTP/1.1" && version != "HTTP/1.0")
    return fail(505, "HTTP version '" + std::string(version.substr(0, 20)) + "': expected HTTP/1.1 or HTTP/1.0");
  if (target.empty() || target.front() != '/')
    return fail(400, "request target '" + std::string(target.substr(0, 200)) + "': expected a path starting with /");
  const auto q = target.find('?');
  r.path = std::string(target.substr(0, q));
  if (q != std::string_view::npos) r.query = std::string(target.substr(q + 1));
  // Headers.
  std::size_t pos = line_end == std::string_view::npos ? head.size() : line_end + 2;
  while (pos < head.size()) {
    auto next = head.find("\r\n", pos);
    if (next == std::string_view::npos) next = head.size();
    const std::string_view h = head.substr(pos, next - pos);
    const auto colon = h.find(':');
    if (colon == std::string_view::npos || colon == 0 || trim(h.substr(0, colon)).size() != colon)
      return fail(400, "bad header line '" + std::string(h.substr(0, 200)) + "': expected NAME: VALUE");
    r.headers[lower(h.substr(0, colon))] = std::string(trim(h.substr(colon + 1)));
    pos = next + 2;
  }
  if (!r.header("transfer-encoding").empty())
    return fail(501, "Transfer-Encoding is not supported: send the body with Content-Length");
  std::size_t length = 0;
  if (const std::string_view cl = r.header("content-length"); !cl.empty()) {
    const auto [ptr, ec] = std::from_chars(cl.data(), cl.data() + cl.size(), length);
    if (ec != std::errc() || ptr != cl.data() + cl.size())
      return fail(400, "Content-Length '" + std::string(cl.substr(0, 40)) + "': expected a number of bytes");
    if (length > kMaxBody) return fail(413, "body of " + std::to_string(length) + " bytes: at most " + std::to_string(kMaxBody));
  }
  const std::size_t body_start = end + 4;
  if (bytes.size() < body_start + length) return {};  // the rest of the body later
  r.body = std::string(bytes.substr(body_start, length));
  p.kind = Parsed::Kind::complete;
  return p;
}

std::optional<std::map<std::string, std::string, std::less<>>> parse_form(std::string_view text) {
  std::map<std::string, std::string, std::less<>> out;
  auto decode = [](std::string_view s) -> std::optional<std::string> {
    std::string d;
    for (std::size_t i = 0; i < s.size(); ++i) {
      if (s[i] == '+') {
        d += ' ';
      } else if (s[i] == '%') {
        if (i + 2 >= s.size()) return std::nullopt;
        const int hi = hex(s[i + 1]), lo = hex(s[i + 2]);
        if (hi < 0 || lo < 0) return std::nullopt;
        d += static_cast<char>(hi * 16 + lo);
        i += 2;
      } else {
        d += s[i];
      }
    }
    return d;
  };
  std::size_t pos = 0;
  while (pos <= text.size()) {
    auto amp = text.find('&', pos);
    if (amp == std::string_view::npos) amp = text.size();
    const std::string_view pair = text.substr(pos, amp - pos);
    if (!pair.empty()) {
      const auto eq = pair.find('=');
      auto name = decode(pair.substr(0, eq));
      auto value = decode(eq == std::string_view::npos ? std::string_view{} : pair.substr(eq + 1));
      if (!name || !value) return std::nullopt;
      out[*name] = *value;
    }
    pos = amp + 1;
  }
  return out;
}

std::string_view reason(int status) {
  switch (status) {
    case 200: return "OK";
    case 400: return "Bad Request";
    case 403: return "Forbidden";
    case 404: return "Not Found";
    case 405: return "Method Not Allowed";
    case 413: return "Content Too Large";
    case 422: return "Unprocessable Content";
    case 431: return "Request Header Fields Too Large";
    case 500: return "Internal Server Error";
    case 501: return "Not Implemented";
    case 502: return "Bad Gateway";
    case 503: return "Service Unavailable";
    case 505: return "HTTP Version Not Supported";
    default: return "Error";
  }
}

namespace {
std::string head(int status, std::string_view content_type) {
  std::string h = "HTTP/1.1 " + std::to_string(status) + " " + std::string(reason(status)) + "\r\n";
  h += "Content-Type: " + std::string(content_type) + "\r\n";
  // Nothing from elsewhere: the page, its script and dygraphs are all served by the view.
  h += "Content-Security-Policy: default-src 'self'\r\n";
  h += "X-Content-Type-Options: nosniff\r\n";
  h += "Cache-Control: no-store\r\n";
  h += "Connection: close\r\n";
  return h;
}
}  // namespace

std::string response(int status, std::string_view content_type, std::string_view body) {
  std::string r = head(status, content_type);
  r += "Content-Length: " + std::to_string(body.size()) + "\r\n\r\n";
  r += body;
  return r;
}

std::string error_response(int status, std::string_view message) {
  return response(status, "application/json", "{\"ok\":false,\"error\":" + json::quote(message) + "}\n");
}

std::string event_stream_head() { return head(200, "text/event-stream") + "\r\n"; }

std::string_view content_type_of(std::string_view path) {
  if (path.ends_with(".html")) return "text/html; charset=utf-8";
  if (path.ends_with(".js")) return "text/javascript; charset=utf-8";
  if (path.ends_with(".css")) return "text/css; charset=utf-8";
  if (path.ends_with(".csv")) return "text/csv; charset=utf-8";
  return {};
}

}  // namespace teleop::view
