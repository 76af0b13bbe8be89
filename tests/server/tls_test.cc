// TLS and mutual TLS, with certificates the test makes with the openssl command.
#include <cstdlib>

#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"
#include "tests/server/server_process.h"

namespace opportune::testing {
namespace {

// A CA, a server certificate for localhost / 127.0.0.1 and a client certificate, all
// signed by the CA; and a second, unrelated CA.
bool MakeCertificates(const std::string& dir) {
  const std::string key = "-newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes";
  const std::string q = " >/dev/null 2>&1";
  const std::vector<std::string> commands = {
      absl::StrCat("cd ", dir, " && openssl req -x509 ", key,
                   " -keyout ca.key -out ca.pem -days 2 -subj /CN=opportune-test-ca", q),
      absl::StrCat("cd ", dir, " && openssl req -x509 ", key,
                   " -keyout other.key -out other.pem -days 2 -subj /CN=other-ca", q),
      absl::StrCat("cd ", dir,
                   " && printf 'subjectAltName=DNS:localhost,IP:127.0.0.1' > san.ext"),
      absl::StrCat("cd ", dir, " && openssl req ", key,
                   " -keyout server.key -out server.csr -subj /CN=localhost", q),
      absl::StrCat("cd ", dir,
                   " && openssl x509 -req -in server.csr -CA ca.pem -CAkey ca.key "
                   "-CAcreateserial -out server.pem -days 2 -extfile san.ext",
                   q),
      absl::StrCat("cd ", dir, " && openssl req ", key,
                   " -keyout client.key -out client.csr -subj /CN=fleet-manager", q),
      absl::StrCat("cd ", dir,
                   " && openssl x509 -req -in client.csr -CA ca.pem -CAkey ca.key "
                   "-CAcreateserial -out client.pem -days 2",
                   q),
  };
  for (const std::string& c : commands) {
    if (std::system(c.c_str()) != 0) {
      ADD_FAILURE() << "failed: " << c;
      return false;
    }
  }
  return true;
}

absl::Status Ping(const ServerProcess& server, const std::string& ca,
                  const std::string& cert, const std::string& key) {
  client::ClientOptions o = server.ClientOptionsFor();
  o.tls_ca = ca;
  o.tls_cert = cert;
  o.tls_key = key;
  o.tls_server_name = ca.empty() ? "" : "localhost";
  o.deadline = std::chrono::milliseconds(5000);
  absl::StatusOr<std::unique_ptr<client::Client>> c = client::Client::Connect(o);
  if (!c.ok()) return c.status();
  return (*c)->GetServerStatus().status();
}

TEST(TlsTest, ServerCertificateAndMutualTls) {
  const std::string dir = MakeTempDir("tls");
  ASSERT_TRUE(MakeCertificates(dir));
  const std::string ca = dir + "/ca.pem";
  {
    auto server =
        ServerProcess::Start(dir, {"--store=memory", "--tls-cert=" + dir + "/server.pem",
                                   "--tls-key=" + dir + "/server.key"});
    ASSERT_TRUE(server.ok()) << server.status();
    EXPECT_TRUE(Ping(**server, ca, "", "").ok());
    EXPECT_FALSE(Ping(**server, "", "", "").ok());                  // plaintext
    EXPECT_FALSE(Ping(**server, dir + "/other.pem", "", "").ok());  // untrusted server
  }
  {
    auto server = ServerProcess::Start(
        dir, {"--store=memory", "--tls-cert=" + dir + "/server.pem",
              "--tls-key=" + dir + "/server.key", "--tls-client-ca=" + ca});
    ASSERT_TRUE(server.ok()) << server.status();
    const absl::Status with_cert =
        Ping(**server, ca, dir + "/client.pem", dir + "/client.key");
    EXPECT_TRUE(with_cert.ok()) << with_cert;
    EXPECT_FALSE(Ping(**server, ca, "", "").ok());  // no client certificate
    // A client certificate signed by another CA is refused too.
    EXPECT_FALSE(Ping(**server, ca, dir + "/other.pem", dir + "/other.key").ok());
  }
  // Half a TLS configuration is a start-up error, not a plaintext server.
  auto broken =
      ServerProcess::Start(dir, {"--store=memory", "--tls-key=" + dir + "/server.key"});
  EXPECT_FALSE(broken.ok());
}

}  // namespace
}  // namespace opportune::testing
