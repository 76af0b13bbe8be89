// The gRPC face of the SessionManager: authentication (bearer token -> tenant),
// draining, deadlines and cancellation polled inside long calls, request metrics and
// logs, and the mapping of errors to gRPC codes with details (proto/status_details.h).
//
// The short streams UploadBlob and CreateSession run on gRPC's synchronous thread
// pool, which server_main bounds. The unary calls use the callback API and run on the
// CallPool, where a burst waits its turn instead of being refused. The two action
// streams use the callback API too and are served by ActionStreams
// (server/action_streams.h): an open stream holds no thread, and a slow update holds
// up its own stream, never the others' reads and writes.
#ifndef OPPORTUNE_SERVER_PLANNER_SERVICE_H_
#define OPPORTUNE_SERVER_PLANNER_SERVICE_H_

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

#include "absl/functional/any_invocable.h"
#include "absl/status/statusor.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "opportune/v1/opportune.grpc.pb.h"
#include "server/action_streams.h"
#include "server/call_pool.h"
#include "server/metrics.h"
#include "server/session_manager.h"
#include "server/tenants.h"

namespace opportune::server {

// Every method but the two client- and server-streaming ones (UploadBlob,
// CreateSession) on the callback API: the action streams hold no thread while open,
// and the unary calls queue for the CallPool instead of being refused when gRPC's
// synchronous pool is spent.
using PlannerServiceBase = v1::Planner::WithCallbackMethod_ValidateSpecification<
    v1::Planner::WithCallbackMethod_GetSession<v1::Planner::WithCallbackMethod_ListSessions<
        v1::Planner::WithCallbackMethod_DeleteSession<
            v1::Planner::WithCallbackMethod_CreateRobot<
                v1::Planner::WithCallbackMethod_GetRobot<
                    v1::Planner::WithCallbackMethod_ListRobots<
                        v1::Planner::WithCallbackMethod_DeleteRobot<
                            v1::Planner::WithCallbackMethod_GetAction<
                                v1::Planner::WithCallbackMethod_StreamActions<
                                    v1::Planner::WithCallbackMethod_StreamActionBatches<
                                        v1::Planner::WithCallbackMethod_ExportAutomaton<
                                            v1::Planner::
                                                WithCallbackMethod_CompareOutcomes<
                                                    v1::Planner::
                                                        WithCallbackMethod_GetServerStatus<
                                                            v1::Planner::
                                                                Service>>>>>>>>>>>>>>;

class PlannerService final : public PlannerServiceBase {
 public:
  PlannerService(SessionManager* manager, const Tenants* tenants, Metrics* metrics,
                 const StreamOptions& streams = {}, const CallPool::Options& calls = {});
  ~PlannerService() override;
  PlannerService(const PlannerService&) = delete;
  PlannerService& operator=(const PlannerService&) = delete;

  // From now on every new call is UNAVAILABLE and long calls stop; open streams end
  // with UNAVAILABLE / DRAINING at once, or once their current update is answered.
  void StartDraining();
  bool draining() const { return draining_; }
  // Calls whose handler is running (streams until they end): the drain waits for
  // these to finish, within its window.
  int calls_in_flight() const { return in_flight_.load(); }
  // Action streams open now (ServerStatus.open_streams).
  uint64_t open_streams() const { return streams_->open(); }
  // Unary calls waiting for a call thread now (ServerStatus.queued_calls).
  uint64_t queued_calls() const { return calls_.queued(); }
  // Bounds the work of one call whatever its deadline (0: only the deadline does).
  void set_max_work_seconds(double seconds) { max_work_seconds_ = seconds; }

  grpc::Status UploadBlob(grpc::ServerContext* context,
                          grpc::ServerReader<v1::UploadBlobRequest>* reader,
                          v1::Blob* response) override;
  grpc::ServerUnaryReactor* ValidateSpecification(
      grpc::CallbackServerContext* context,
      const v1::ValidateSpecificationRequest* request,
      v1::ValidateSpecificationResponse* response) override;
  grpc::Status CreateSession(
      grpc::ServerContext* context, const v1::CreateSessionRequest* request,
      grpc::ServerWriter<v1::CreateSessionResponse>* writer) override;
  grpc::ServerUnaryReactor* GetSession(grpc::CallbackServerContext* context,
                                       const v1::GetSessionRequest* request,
                                       v1::Session* response) override;
  grpc::ServerUnaryReactor* ListSessions(grpc::CallbackServerContext* context,
                                         const v1::ListSessionsRequest* request,
                                         v1::ListSessionsResponse* response) override;
  grpc::ServerUnaryReactor* DeleteSession(grpc::CallbackServerContext* context,
                                          const v1::DeleteSessionRequest* request,
                                          v1::DeleteSessionResponse* response) override;
  grpc::ServerUnaryReactor* CreateRobot(grpc::CallbackServerContext* context,
                                        const v1::CreateRobotRequest* request,
                                        v1::Robot* response) override;
  grpc::ServerUnaryReactor* GetRobot(grpc::CallbackServerContext* context,
                                     const v1::GetRobotRequest* request,
                                     v1::Robot* response) override;
  grpc::ServerUnaryReactor* ListRobots(grpc::CallbackServerContext* context,
                                       const v1::ListRobotsRequest* request,
                                       v1::ListRobotsResponse* response) override;
  grpc::ServerUnaryReactor* DeleteRobot(grpc::CallbackServerContext* context,
                                        const v1::DeleteRobotRequest* request,
                                        v1::DeleteRobotResponse* response) override;
  grpc::ServerUnaryReactor* GetAction(grpc::CallbackServerContext* context,
                                      const v1::GetActionRequest* request,
                                      v1::ActionResponse* response) override;
  grpc::ServerBidiReactor<v1::RobotUpdate, v1::StreamActionsResponse>* StreamActions(
      grpc::CallbackServerContext* context) override;
  grpc::ServerBidiReactor<v1::RobotUpdateBatch, v1::ActionBatch>* StreamActionBatches(
      grpc::CallbackServerContext* context) override;
  grpc::ServerUnaryReactor* ExportAutomaton(
      grpc::CallbackServerContext* context, const v1::ExportAutomatonRequest* request,
      v1::ExportAutomatonResponse* response) override;
  grpc::ServerUnaryReactor* CompareOutcomes(
      grpc::CallbackServerContext* context, const v1::CompareOutcomesRequest* request,
      v1::CompareOutcomesResponse* response) override;
  grpc::ServerUnaryReactor* GetServerStatus(grpc::CallbackServerContext* context,
                                            const v1::GetServerStatusRequest* request,
                                            v1::ServerStatus* response) override;

 private:
  // Counts a handler as running from its first line to its return.
  class CallScope {
   public:
    explicit CallScope(const PlannerService* service)
        : service_(service), start_(absl::Now()) {
      ++service_->in_flight_;
    }
    ~CallScope() { --service_->in_flight_; }
    CallScope(const CallScope&) = delete;
    CallScope& operator=(const CallScope&) = delete;
    absl::Time start() const { return start_; }

   private:
    const PlannerService* service_;
    absl::Time start_;
  };

  // Identifiers a call's log line names.
  struct CallLog {
    std::string session;
    std::string robot;
  };
  // A unary call's work once admitted (tenant known): fills the response, returns
  // the call's status and may name the robot it made in `log`.
  using UnaryWork =
      absl::AnyInvocable<absl::Status(const std::string& tenant, CallLog& log) &&>;
  // Queues the call on the call pool; there it is admitted (drain, token), its
  // deadline and cancellation checked once more (it may have waited), `work` run and
  // the call finished. Refused at once when the pool's queue is full or the memory
  // budget cannot hold the request.
  grpc::ServerUnaryReactor* Serve(grpc::CallbackServerContext* context,
                                  const char* method,
                                  const google::protobuf::Message& request, CallLog log,
                                  UnaryWork work);

  // Draining and authentication; the caller's tenant.
  absl::StatusOr<std::string> Admit(grpc::ServerContextBase* context) const;
  // CANCELLED, DEADLINE_EXCEEDED or UNAVAILABLE (draining) once the call must stop.
  StopFn StopFor(grpc::ServerContextBase* context) const;
  // StopFor, and DEADLINE_EXCEEDED / SOLVE_TOO_LONG once the call's work (a solve, a
  // translation) has run for --max-solve-seconds.
  StopFn StopWorkFor(grpc::ServerContextBase* context) const;
  // Counts, logs and maps the result of a call.
  grpc::Status Finish(const char* method, absl::Time start, const absl::Status& status,
                      const std::string& session = "",
                      const std::string& robot = "") const;

  SessionManager* manager_;
  const Tenants* tenants_;
  Metrics* metrics_;
  std::atomic<bool> draining_{false};
  mutable std::atomic<int> in_flight_{0};
  double max_work_seconds_ = 0;
  std::unique_ptr<ActionStreams> streams_;
  // Last: destroyed first, it runs what is queued while everything it uses is alive.
  CallPool calls_;
};

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_PLANNER_SERVICE_H_
