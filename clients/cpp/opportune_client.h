// A small C++ client for the opportune planning service: connection set-up (plaintext,
// TLS, mutual TLS; bearer token; the session routing header), every RPC as a method
// returning absl::Status(Or) with the server's error details decoded
// (proto/status_details.h: rpc::FieldOf, rpc::ReasonOf, rpc::MetadataOf), chunked
// uploads of large files, and models read from local files.
#ifndef OPPORTUNE_CLIENTS_CPP_OPPORTUNE_CLIENT_H_
#define OPPORTUNE_CLIENTS_CPP_OPPORTUNE_CLIENT_H_

#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "grpcpp/grpcpp.h"
#include "opportune/v1/opportune.grpc.pb.h"
#include "proto/status_details.h"

namespace opportune::client {

struct ClientOptions {
  std::string target = "127.0.0.1:50051";
  std::string token;     // sent as `authorization: Bearer TOKEN` when set
  std::string tls_ca;    // PEM file: use TLS and trust this CA
  std::string tls_cert;  // PEM files: present a client certificate (mutual TLS)
  std::string tls_key;
  std::string tls_server_name;  // override the name checked in the server's certificate
  std::chrono::milliseconds deadline{60000};                          // per unary call
  std::chrono::milliseconds session_deadline{std::chrono::hours(1)};  // CreateSession
};

// Files as a model source: inline when small, uploaded in chunks (deduplicated by
// hash) when larger than `inline_limit`. `.json`, `.grid`, or PRISM `.tra` + `.lab`
// (+ `.sta`), as the offline tools read them.
struct ModelFileNames {
  std::string model;
  std::string lab;
  std::string sta;
};

class Client;

// A bidirectional stream: Send messages, Read the answers in order.
template <typename Out, typename In>
class BidiStream {
 public:
  bool Send(const Out& message) { return rw_->Write(message); }
  bool Read(In& answer) { return rw_->Read(&answer); }
  // Half-closes, drains nothing further and returns the stream's final status.
  absl::Status Finish() {
    if (!closed_) {
      rw_->WritesDone();
      closed_ = true;
    }
    In ignored;
    while (rw_->Read(&ignored)) {
    }
    return rpc::FromGrpcStatus(rw_->Finish());
  }
  void Cancel() { context_.TryCancel(); }

 private:
  friend class Client;
  grpc::ClientContext context_;
  std::unique_ptr<grpc::ClientReaderWriter<Out, In>> rw_;
  bool closed_ = false;
};

// StreamActions: one robot update per message.
using ActionStream = BidiStream<v1::RobotUpdate, v1::StreamActionsResponse>;
// StreamActionBatches: many robots' updates per message (a fleet's tick).
using ActionBatchStream = BidiStream<v1::RobotUpdateBatch, v1::ActionBatch>;

class Client {
 public:
  // The page size the list methods ask for by default: the server's maximum.
  static constexpr int kListPageSize = 1000;

  static absl::StatusOr<std::unique_ptr<Client>> Connect(const ClientOptions& options);

  absl::StatusOr<v1::Blob> Upload(const std::string& bytes, size_t chunk_bytes = 1 << 20);
  absl::StatusOr<v1::ModelSource> ModelFromFiles(const ModelFileNames& files,
                                                 size_t inline_limit = 1 << 20);

  absl::StatusOr<v1::ValidateSpecificationResponse> ValidateSpecification(
      const v1::Specification& spec);
  // Streams progress to `progress` (may be null), returns the session summary.
  absl::StatusOr<v1::Session> CreateSession(
      const v1::CreateSessionRequest& request,
      const std::function<void(const v1::Progress&)>& progress = nullptr);
  absl::StatusOr<v1::Session> GetSession(const std::string& session_id);
  // Every session of the caller, by id: the pages followed, `page_size` a page (the
  // server takes at most 1000).
  absl::StatusOr<std::vector<v1::Session>> ListSessions(int page_size = kListPageSize);
  // One page: `page_token` "" for the first, then the last page's next_page_token
  // (empty after the last page).
  absl::StatusOr<v1::ListSessionsResponse> ListSessionsPage(
      int page_size, const std::string& page_token = "");
  absl::Status DeleteSession(const std::string& session_id);

  absl::StatusOr<v1::Robot> CreateRobot(const v1::CreateRobotRequest& request);
  absl::StatusOr<v1::Robot> GetRobot(const std::string& session_id,
                                     const std::string& robot_id);
  // Every robot of the session, by id, the pages followed as ListSessions does.
  absl::StatusOr<std::vector<v1::Robot>> ListRobots(const std::string& session_id,
                                                    int page_size = kListPageSize);
  absl::StatusOr<v1::ListRobotsResponse> ListRobotsPage(
      const std::string& session_id, int page_size, const std::string& page_token = "");
  absl::Status DeleteRobot(const std::string& session_id, const std::string& robot_id);

  absl::StatusOr<v1::ActionResponse> GetAction(const v1::GetActionRequest& request);
  // `session_id` only sets the routing header (one session per stream keeps a proxy's
  // hashing simple; the server accepts any of the caller's sessions).
  std::unique_ptr<ActionStream> OpenActionStream(const std::string& session_id = "");
  std::unique_ptr<ActionBatchStream> OpenActionBatchStream(
      const std::string& session_id = "");

  absl::StatusOr<v1::ExportAutomatonResponse> ExportAutomaton(
      const std::string& session_id, v1::ExportFormat format);
  absl::StatusOr<v1::CompareOutcomesResponse> CompareOutcomes(
      const v1::CompareOutcomesRequest& request);
  absl::StatusOr<v1::ServerStatus> GetServerStatus();

  v1::Planner::Stub& stub() { return *stub_; }
  const std::shared_ptr<grpc::Channel>& channel() const { return channel_; }
  // A context with the token, the routing header and the unary deadline.
  void Prepare(grpc::ClientContext& context, const std::string& session_id,
               std::chrono::milliseconds deadline) const;

 private:
  Client(ClientOptions options, std::shared_ptr<grpc::Channel> channel);

  ClientOptions options_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Planner::Stub> stub_;
};

}  // namespace opportune::client

#endif  // OPPORTUNE_CLIENTS_CPP_OPPORTUNE_CLIENT_H_
