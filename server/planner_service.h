// The gRPC face of the SessionManager: authentication (bearer token -> tenant),
// draining, deadlines and cancellation polled inside long calls, request metrics and
// logs, and the mapping of errors to gRPC codes with details (proto/status_details.h).
#ifndef OPPORTUNE_SERVER_PLANNER_SERVICE_H_
#define OPPORTUNE_SERVER_PLANNER_SERVICE_H_

#include <atomic>
#include <string>

#include "absl/status/statusor.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "opportune/v1/opportune.grpc.pb.h"
#include "server/metrics.h"
#include "server/session_manager.h"
#include "server/tenants.h"

namespace opportune::server {

class PlannerService final : public v1::Planner::Service {
 public:
  PlannerService(SessionManager* manager, const Tenants* tenants, Metrics* metrics);

  // From now on every new call is UNAVAILABLE and long calls stop.
  void StartDraining() { draining_ = true; }
  bool draining() const { return draining_; }
  // Calls whose handler is running (streams until they end): the drain waits for
  // these to finish, within its window.
  int calls_in_flight() const { return in_flight_.load(); }
  // Bounds the work of one call whatever its deadline (0: only the deadline does).
  void set_max_work_seconds(double seconds) { max_work_seconds_ = seconds; }

  grpc::Status UploadBlob(grpc::ServerContext* context,
                          grpc::ServerReader<v1::UploadBlobRequest>* reader,
                          v1::Blob* response) override;
  grpc::Status ValidateSpecification(
      grpc::ServerContext* context, const v1::ValidateSpecificationRequest* request,
      v1::ValidateSpecificationResponse* response) override;
  grpc::Status CreateSession(
      grpc::ServerContext* context, const v1::CreateSessionRequest* request,
      grpc::ServerWriter<v1::CreateSessionResponse>* writer) override;
  grpc::Status GetSession(grpc::ServerContext* context,
                          const v1::GetSessionRequest* request,
                          v1::Session* response) override;
  grpc::Status ListSessions(grpc::ServerContext* context,
                            const v1::ListSessionsRequest* request,
                            v1::ListSessionsResponse* response) override;
  grpc::Status DeleteSession(grpc::ServerContext* context,
                             const v1::DeleteSessionRequest* request,
                             v1::DeleteSessionResponse* response) override;
  grpc::Status CreateRobot(grpc::ServerContext* context,
                           const v1::CreateRobotRequest* request,
                           v1::Robot* response) override;
  grpc::Status GetRobot(grpc::ServerContext* context, const v1::GetRobotRequest* request,
                        v1::Robot* response) override;
  grpc::Status ListRobots(grpc::ServerContext* context,
                          const v1::ListRobotsRequest* request,
                          v1::ListRobotsResponse* response) override;
  grpc::Status DeleteRobot(grpc::ServerContext* context,
                           const v1::DeleteRobotRequest* request,
                           v1::DeleteRobotResponse* response) override;
  grpc::Status GetAction(grpc::ServerContext* context,
                         const v1::GetActionRequest* request,
                         v1::ActionResponse* response) override;
  grpc::Status StreamActions(grpc::ServerContext* context,
                             grpc::ServerReaderWriter<v1::StreamActionsResponse,
                                                      v1::RobotUpdate>* stream) override;
  grpc::Status StreamActionBatches(
      grpc::ServerContext* context,
      grpc::ServerReaderWriter<v1::ActionBatch, v1::RobotUpdateBatch>* stream) override;
  grpc::Status ExportAutomaton(grpc::ServerContext* context,
                               const v1::ExportAutomatonRequest* request,
                               v1::ExportAutomatonResponse* response) override;
  grpc::Status CompareOutcomes(grpc::ServerContext* context,
                               const v1::CompareOutcomesRequest* request,
                               v1::CompareOutcomesResponse* response) override;
  grpc::Status GetServerStatus(grpc::ServerContext* context,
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

  // Draining and authentication; the caller's tenant.
  absl::StatusOr<std::string> Admit(grpc::ServerContext* context) const;
  // CANCELLED, DEADLINE_EXCEEDED or UNAVAILABLE (draining) once the call must stop.
  StopFn StopFor(grpc::ServerContext* context) const;
  // StopFor, and DEADLINE_EXCEEDED / SOLVE_TOO_LONG once the call's work (a solve, a
  // translation) has run for --max-solve-seconds.
  StopFn StopWorkFor(grpc::ServerContext* context) const;
  // One streamed update's result (action or error) into `out`, counted and logged.
  void Report(const v1::RobotUpdate& update, absl::StatusOr<v1::ActionResponse> result,
              v1::StreamActionsResponse& out) const;
  // Counts, logs and maps the result of a call.
  grpc::Status Finish(const char* method, absl::Time start, const absl::Status& status,
                      const std::string& session = "",
                      const std::string& robot = "") const;

  SessionManager* manager_;
  const Tenants* tenants_;
  Metrics* metrics_;
  std::atomic<bool> draining_{false};
  mutable std::atomic<int> in_flight_{0};
  std::atomic<uint64_t> open_streams_{0};  // ServerStatus.open_streams
  double max_work_seconds_ = 0;
};

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_PLANNER_SERVICE_H_
