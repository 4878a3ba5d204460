// teleopctl view's HTTP (daemon/src/view/http.hpp) and --listen: what it accepts, and the exact
// words of each refusal.
#include <gtest/gtest.h>

#include "teleop/error.hpp"
#include "view/http.hpp"
#include "view/view_server.hpp"

namespace teleop::view {
namespace {

TEST(ViewHttp, ACompleteGetWithQueryAndHeaders) {
  const Parsed p = parse_request("GET /api/status?x=1 HTTP/1.1\r\nHost: 127.0.0.1:8321\r\nX-Teleop-View:  1 \r\n\r\n");
  ASSERT_EQ(p.kind, Parsed::Kind::complete) << p.error;
  EXPECT_EQ(p.request.method, "GET");
  EXPECT_EQ(p.request.path, "/api/status");
  EXPECT_EQ(p.request.query, "x=1");
  EXPECT_EQ(p.request.header("host"), "127.0.0.1:8321");
  EXPECT_EQ(p.request.header("x-teleop-view"), "1");
  EXPECT_EQ(p.request.header("absent"), "");
}

TEST(ViewHttp, WaitsForTheHeadAndTheBody) {
  EXPECT_EQ(parse_request("GET / HTTP/1.1\r\nHost: a").kind, Parsed::Kind::incomplete);
  const std::string post = "POST /api/set HTTP/1.1\r\nContent-Length: 9\r\n\r\nkey=a";
  EXPECT_EQ(parse_request(post).kind, Parsed::Kind::incomplete);
  const Parsed p = parse_request(post + "&v=1");
  ASSERT_EQ(p.kind, Parsed::Kind::complete);
  EXPECT_EQ(p.request.body, "key=a&v=1");
}

TEST(ViewHttp, BadRequestsSayWhatWasExpected) {
  auto error = [](std::string_view bytes) {
    const Parsed p = parse_request(bytes);
    EXPECT_EQ(p.kind, Parsed::Kind::error) << bytes;
    return std::to_string(p.status) + " " + p.error;
  };
  EXPECT_EQ(error("GET /\r\n\r\n"), "400 bad request line 'GET /': expected METHOD PATH HTTP/1.1");
  EXPECT_EQ(error("get / HTTP/1.1\r\n\r\n"), "400 bad method 'get': expected GET or POST");
  EXPECT_EQ(error("GET / HTTP/2\r\n\r\n"), "505 HTTP version 'HTTP/2': expected HTTP/1.1 or HTTP/1.0");
  EXPECT_EQ(error("GET x HTTP/1.1\r\n\r\n"), "400 request target 'x': expected a path starting with /");
  EXPECT_EQ(error("GET / HTTP/1.1\r\nno colon\r\n\r\n"), "400 bad header line 'no colon': expected NAME: VALUE");
  EXPECT_EQ(error("POST / HTTP/1.1\r\nContent-Length: 12x\r\n\r\n"),
            "400 Content-Length '12x': expected a number of bytes");
  EXPECT_EQ(error("POST / HTTP/1.1\r\nContent-Length: 5000\r\n\r\n"), "413 body of 5000 bytes: at most 4096");
  EXPECT_EQ(error("POST / HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n"),
            "501 Transfer-Encoding is not supported: send the body with Content-Length");
  EXPECT_EQ(error(std::string(kMaxHead + 1, 'a')), "431 request head longer than 16384 bytes");
}

TEST(ViewHttp, FormDecoding) {
  const auto f = parse_form("key=passivity.friction%5B0%5D.coulomb&value=0.25+x&empty=");
  ASSERT_TRUE(f);
  EXPECT_EQ(f->at("key"), "passivity.friction[0].coulomb");
  EXPECT_EQ(f->at("value"), "0.25 x");
  EXPECT_EQ(f->at("empty"), "");
  EXPECT_FALSE(parse_form("key=%zz"));
  EXPECT_FALSE(parse_form("key=%4"));
}

TEST(ViewHttp, EveryResponseForbidsOutsideResources) {
  const std::string r = response(200, "text/html", "<p>");
  EXPECT_TRUE(r.starts_with("HTTP/1.1 200 OK\r\n"));
  EXPECT_NE(r.find("\r\nContent-Security-Policy: default-src 'self'\r\n"), std::string::npos);
  EXPECT_NE(r.find("\r\nContent-Length: 3\r\n\r\n<p>"), std::string::npos);
  EXPECT_NE(event_stream_head().find("Content-Type: text/event-stream\r\n"), std::string::npos);
  EXPECT_NE(event_stream_head().find("default-src 'self'"), std::string::npos);
  EXPECT_EQ(error_response(403, "no").substr(0, 22), "HTTP/1.1 403 Forbidden");
}

TEST(ViewListen, LoopbackByDefaultOthersMarked) {
  EXPECT_TRUE(parse_listen("127.0.0.1:8321").loopback);
  EXPECT_EQ(parse_listen("127.0.0.1:8321").port, 8321);
  EXPECT_TRUE(parse_listen("localhost:0").loopback);
  EXPECT_FALSE(parse_listen("0.0.0.0:8321").loopback);
  EXPECT_FALSE(parse_listen("192.168.1.5:80").loopback);
  try {
    (void)parse_listen("127.0.0.1:99999");
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::usage);
    EXPECT_STREQ(e.what(), "--listen '127.0.0.1:99999': port '99999' is not in [0, 65535]; expected HOST:PORT with an "
                           "IPv4 address, e.g. 127.0.0.1:8321");
  }
  EXPECT_THROW((void)parse_listen("example.org:80"), Error);
  EXPECT_THROW((void)parse_listen("8321"), Error);
}

}  // namespace
}  // namespace teleop::view
