// A fixture whose suite shares one server: started in SetUpTestSuite (in a fresh
// directory), stopped after the suite's last test. A server start costs seconds under
// the sanitizers; the suite's tests keep apart by their own sessions.
#ifndef OPPORTUNE_TESTS_SERVER_SUITE_SERVER_H_
#define OPPORTUNE_TESTS_SERVER_SUITE_SERVER_H_

#include <memory>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "tests/server/server_process.h"

namespace opportune::testing {

// `Suite` (the deriving fixture) gives each suite its own server.
template <typename Suite>
class SuiteServerTest : public ::testing::Test {
 protected:
  // For SetUpTestSuite: the suite's directory (files the flags name go here first),
  // then the server.
  static const std::string& MakeSuiteDir(const std::string& name) {
    dir_ = new std::string(MakeTempDir(name));
    return *dir_;
  }
  static void StartServer(const std::vector<std::string>& flags) {
    ASSERT_NE(dir_, nullptr) << "MakeSuiteDir first";
    absl::StatusOr<std::unique_ptr<ServerProcess>> s = ServerProcess::Start(*dir_, flags);
    ASSERT_TRUE(s.ok()) << s.status();
    server_ = s->release();
  }
  static void TearDownTestSuite() {
    delete server_;
    server_ = nullptr;
    delete dir_;
    dir_ = nullptr;
  }
  // Deriving fixtures call it first: ASSERT_NO_FATAL_FAILURE(SuiteServerTest::SetUp()).
  void SetUp() override {
    ASSERT_NE(server_, nullptr) << "the suite's server did not start";
  }

  static ServerProcess& server() { return *server_; }

 private:
  static inline std::string* dir_ = nullptr;
  static inline ServerProcess* server_ = nullptr;
};

}  // namespace opportune::testing

#endif  // OPPORTUNE_TESTS_SERVER_SUITE_SERVER_H_
