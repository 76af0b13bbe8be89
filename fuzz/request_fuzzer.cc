// A serialized request, decoded and run through a SessionManager on a memory store, as
// the server would after gRPC hands it over. The first byte picks the method; the rest
// is the message. A session of the running example exists, with robot "r", so that
// robot calls reach the update logic. Every error must map to a wire status that a
// default client can read: at most 1 KiB, valid UTF-8, and one that serializes.
#include <cstdint>
#include <memory>
#include <string>

#include "fuzz/fuzz_checks.h"
#include "proto/status_details.h"
#include "server/metrics.h"
#include "server/session_manager.h"
#include "server/session_store.h"

namespace {

using opportune::server::SessionManager;

constexpr char kTenant[] = "fuzz";

const char kGrid[] =
    "size 3 2\nbattery 3\ncost 1\nregion a 0,0\nregion b 2,1\nstochastic 1,0 N 0.5\n";
const char kSpec[] = "outcome A = F a\noutcome B = F b\nB > A\n";

struct World {
  std::unique_ptr<SessionManager> manager;
  std::string session;
};

World& TheWorld() {
  static World* world = [] {
    auto* w = new World;
    opportune::server::ServerLimits limits;
    limits.max_product_states = 1 << 16;
    limits.max_model_memory_bytes = opportune::fuzz::kModelBudgetBytes;
    limits.max_model_bytes = 1 << 20;
    limits.max_sessions = 64;
    limits.max_robots_per_session = 64;
    limits.solver_threads = 1;
    static opportune::server::Metrics metrics;
    w->manager = SessionManager::Create(opportune::server::NewMemorySessionStore(),
                                        limits, &metrics)
                     .value();
    opportune::v1::CreateSessionRequest r;
    r.mutable_model()->mutable_gridworld()->set_inline_(kGrid);
    r.mutable_specification()->set_text(kSpec);
    const opportune::server::StopFn never = [] { return absl::OkStatus(); };
    w->session = w->manager->CreateSession(kTenant, r, nullptr, never).value().id();
    opportune::v1::CreateRobotRequest robot;
    robot.set_session_id(w->session);
    robot.set_robot_id("r");
    robot.set_state("x=0,y=1,battery=3");
    w->manager->CreateRobot(kTenant, robot, never).value();
    return w;
  }();
  return *world;
}

void CheckWire(const absl::Status& s) {
  if (s.ok()) return;
  const google::rpc::Status rpc = opportune::rpc::ToRpcStatus(s);
  opportune::fuzz::Require(rpc.message().size() <= opportune::kMaxMessageBytes,
                           "a wire message above 1 KiB", rpc.message());
  opportune::fuzz::Require(opportune::EscapeToUtf8(rpc.message()) == rpc.message(),
                           "a wire message that is not valid UTF-8", rpc.message());
  std::string bytes;
  opportune::fuzz::Require(rpc.SerializeToString(&bytes), "a status that cannot be sent");
  google::rpc::Status back;
  opportune::fuzz::Require(back.ParseFromString(bytes), "a status a client cannot read");
  opportune::fuzz::Require(
      s.code() != absl::StatusCode::kInternal && s.code() != absl::StatusCode::kUnknown,
      "an internal error for a request", s.message());
}

template <typename Message>
bool Decode(const std::string& bytes, Message& m) {
  return m.ParseFromString(bytes);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  World& w = TheWorld();
  const std::string bytes(reinterpret_cast<const char*>(data) + 1, size - 1);
  const auto deadline = opportune::fuzz::StopAfter(2);
  const opportune::server::StopFn stop = [&]() -> absl::Status {
    return deadline() ? absl::DeadlineExceededError("the input's time is up")
                      : absl::OkStatus();
  };
  switch (data[0] % 6) {
    case 0: {
      opportune::v1::CreateSessionRequest r;
      if (!Decode(bytes, r)) return 0;
      absl::StatusOr<opportune::v1::Session> s =
          w.manager->CreateSession(kTenant, r, nullptr, stop);
      CheckWire(s.status());
      if (s.ok()) w.manager->DeleteSession(kTenant, s->id()).IgnoreError();
      break;
    }
    case 1: {
      opportune::v1::GetActionRequest r;
      if (!Decode(bytes, r)) return 0;
      if (r.session_id().empty()) r.set_session_id(w.session);
      CheckWire(w.manager->Act(kTenant, r, stop).status());
      break;
    }
    case 2: {
      opportune::v1::CreateRobotRequest r;
      if (!Decode(bytes, r)) return 0;
      if (r.session_id().empty()) r.set_session_id(w.session);
      absl::StatusOr<opportune::v1::Robot> robot =
          w.manager->CreateRobot(kTenant, r, stop);
      CheckWire(robot.status());
      if (robot.ok() && robot->robot_id() != "r") {
        w.manager->DeleteRobot(kTenant, robot->session_id(), robot->robot_id())
            .IgnoreError();
      }
      break;
    }
    case 3: {
      opportune::v1::ValidateSpecificationRequest r;
      if (!Decode(bytes, r)) return 0;
      absl::StatusOr<opportune::v1::ValidateSpecificationResponse> v =
          w.manager->ValidateSpecification(r.specification(), stop);
      CheckWire(v.status());
      if (v.ok()) {
        std::string out;
        opportune::fuzz::Require(v->SerializeToString(&out) &&
                                     opportune::EscapeToUtf8(v->error()) == v->error(),
                                 "a validation answer that cannot be sent", v->error());
      }
      break;
    }
    case 4: {
      opportune::v1::ExportAutomatonRequest r;
      if (!Decode(bytes, r)) return 0;
      if (r.session_id().empty()) r.set_session_id(w.session);
      CheckWire(w.manager->ExportAutomaton(kTenant, r).status());
      break;
    }
    case 5: {
      opportune::v1::CompareOutcomesRequest r;
      if (!Decode(bytes, r)) return 0;
      if (r.session_id().empty()) r.set_session_id(w.session);
      CheckWire(w.manager->CompareOutcomes(kTenant, r).status());
      break;
    }
  }
  return 0;
}
