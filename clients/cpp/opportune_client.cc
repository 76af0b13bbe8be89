#include "clients/cpp/opportune_client.h"

#include <algorithm>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "core/mdp/line_reader.h"
#include "core/util/text_file.h"
#include "proto/status_details.h"
#include "server/content_hash.h"

namespace opportune::client {
namespace {

using rpc::FromGrpcStatus;

constexpr absl::string_view kSessionHeader = "x-opportune-session";

// The routing header is for proxies; an id that no session can have (too long, or
// bytes a header cannot carry) is not sent in it, so the server answers NOT_FOUND
// instead of the transport refusing the call's metadata.
bool IsRoutableSessionId(absl::string_view id) {
  return !id.empty() && id.size() <= 128 && std::all_of(id.begin(), id.end(), [](char c) {
    return absl::ascii_isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' ||
           c == '.';
  });
}

// A file's bytes; `.xz` files are decompressed (the server reads plain text).
absl::StatusOr<std::string> ReadModelFile(const std::string& path) {
  if (!absl::EndsWith(path, ".xz")) {
    std::string text;
    if (absl::Status s = ReadTextFile(path, text); !s.ok()) return s;
    return text;
  }
  absl::StatusOr<std::unique_ptr<mdp::LineReader>> reader = mdp::LineReader::Open(path);
  if (!reader.ok()) return reader.status();
  std::string text;
  absl::string_view line;
  while (true) {
    absl::StatusOr<bool> more = (*reader)->Next(line);
    if (!more.ok()) return more.status();
    if (!*more) break;
    absl::StrAppend(&text, line, "\n");
  }
  return text;
}

}  // namespace

Client::Client(ClientOptions options, std::shared_ptr<grpc::Channel> channel)
    : options_(std::move(options)),
      channel_(std::move(channel)),
      stub_(v1::Planner::NewStub(channel_)) {}

absl::StatusOr<std::unique_ptr<Client>> Client::Connect(const ClientOptions& options) {
  std::shared_ptr<grpc::ChannelCredentials> credentials;
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);
  args.SetMaxSendMessageSize(64 << 20);
  if (options.tls_ca.empty()) {
    if (!options.tls_cert.empty()) {
      return absl::InvalidArgumentError(
          "a client certificate needs TLS: give the CA too");
    }
    credentials = grpc::InsecureChannelCredentials();
  } else {
    grpc::SslCredentialsOptions ssl;
    for (auto [path, text] : {std::pair{&options.tls_ca, &ssl.pem_root_certs},
                              std::pair{&options.tls_cert, &ssl.pem_cert_chain},
                              std::pair{&options.tls_key, &ssl.pem_private_key}}) {
      if (path->empty()) continue;
      if (absl::Status s = ReadTextFile(*path, *text); !s.ok()) return s;
    }
    credentials = grpc::SslCredentials(ssl);
    if (!options.tls_server_name.empty()) {
      args.SetSslTargetNameOverride(options.tls_server_name);
    }
  }
  auto channel = grpc::CreateCustomChannel(options.target, credentials, args);
  return std::unique_ptr<Client>(new Client(options, std::move(channel)));
}

void Client::Prepare(grpc::ClientContext& context, const std::string& session_id,
                     std::chrono::milliseconds deadline) const {
  if (!options_.token.empty()) {
    context.AddMetadata("authorization", absl::StrCat("Bearer ", options_.token));
  }
  if (IsRoutableSessionId(session_id)) {
    context.AddMetadata(std::string(kSessionHeader), session_id);
  }
  context.set_deadline(std::chrono::system_clock::now() + deadline);
}

absl::StatusOr<v1::Blob> Client::Upload(const std::string& bytes, size_t chunk_bytes) {
  grpc::ClientContext context;
  Prepare(context, "", options_.session_deadline);
  v1::Blob blob;
  std::unique_ptr<grpc::ClientWriter<v1::UploadBlobRequest>> writer =
      stub_->UploadBlob(&context, &blob);
  v1::UploadBlobRequest message;
  message.mutable_header()->set_sha256(server::Sha256Hex(bytes));
  message.mutable_header()->set_size(bytes.size());
  // A failed write means the server has answered already (a known blob, or an error):
  // stop sending and read the answer.
  bool open = writer->Write(message);
  for (size_t offset = 0; open && offset < bytes.size(); offset += chunk_bytes) {
    message.Clear();
    message.set_chunk(bytes.substr(offset, chunk_bytes));
    open = writer->Write(message);
  }
  writer->WritesDone();
  absl::Status s = FromGrpcStatus(writer->Finish());
  if (!s.ok()) return s;
  return blob;
}

absl::StatusOr<v1::ModelSource> Client::ModelFromFiles(const ModelFileNames& files,
                                                       size_t inline_limit) {
  auto content = [&](const std::string& path, v1::Content* out) -> absl::Status {
    absl::StatusOr<std::string> bytes = ReadModelFile(path);
    if (!bytes.ok()) return bytes.status();
    if (bytes->size() <= inline_limit) {
      out->set_inline_(*std::move(bytes));
      return absl::OkStatus();
    }
    absl::StatusOr<v1::Blob> blob = Upload(*bytes);
    if (!blob.ok()) return blob.status();
    out->set_blob_sha256(blob->sha256());
    return absl::OkStatus();
  };
  v1::ModelSource source;
  absl::Status s;
  if (absl::EndsWith(files.model, ".json")) {
    s = content(files.model, source.mutable_json());
  } else if (absl::EndsWith(files.model, ".grid")) {
    s = content(files.model, source.mutable_gridworld());
  } else {
    if (files.lab.empty()) {
      return absl::InvalidArgumentError(absl::StrCat(
          "`", files.model, "` is neither .json nor .grid; a PRISM model needs --lab"));
    }
    s = content(files.model, source.mutable_prism()->mutable_tra());
    if (s.ok()) s = content(files.lab, source.mutable_prism()->mutable_lab());
    if (s.ok() && !files.sta.empty())
      s = content(files.sta, source.mutable_prism()->mutable_sta());
  }
  if (!s.ok()) return s;
  return source;
}

absl::StatusOr<v1::ValidateSpecificationResponse> Client::ValidateSpecification(
    const v1::Specification& spec) {
  grpc::ClientContext context;
  Prepare(context, "", options_.deadline);
  v1::ValidateSpecificationRequest request;
  *request.mutable_specification() = spec;
  v1::ValidateSpecificationResponse response;
  absl::Status s =
      FromGrpcStatus(stub_->ValidateSpecification(&context, request, &response));
  if (!s.ok()) return s;
  return response;
}

absl::StatusOr<v1::Session> Client::CreateSession(
    const v1::CreateSessionRequest& request,
    const std::function<void(const v1::Progress&)>& progress) {
  grpc::ClientContext context;
  Prepare(context, "", options_.session_deadline);
  std::unique_ptr<grpc::ClientReader<v1::CreateSessionResponse>> reader =
      stub_->CreateSession(&context, request);
  v1::CreateSessionResponse message;
  v1::Session session;
  bool have_session = false;
  while (reader->Read(&message)) {
    if (message.has_progress() && progress) progress(message.progress());
    if (message.has_session()) {
      session = message.session();
      have_session = true;
    }
  }
  absl::Status s = FromGrpcStatus(reader->Finish());
  if (!s.ok()) return s;
  if (!have_session) return absl::InternalError("the server sent no session summary");
  return session;
}

absl::StatusOr<v1::Session> Client::GetSession(const std::string& session_id) {
  grpc::ClientContext context;
  Prepare(context, session_id, options_.deadline);
  v1::GetSessionRequest request;
  request.set_session_id(session_id);
  v1::Session response;
  absl::Status s = FromGrpcStatus(stub_->GetSession(&context, request, &response));
  if (!s.ok()) return s;
  return response;
}

absl::StatusOr<v1::ListSessionsResponse> Client::ListSessionsPage(
    int page_size, const std::string& page_token) {
  grpc::ClientContext context;
  Prepare(context, "", options_.deadline);
  v1::ListSessionsRequest request;
  request.set_page_size(page_size);
  request.set_page_token(page_token);
  v1::ListSessionsResponse response;
  absl::Status s = FromGrpcStatus(stub_->ListSessions(&context, request, &response));
  if (!s.ok()) return s;
  return response;
}

absl::StatusOr<std::vector<v1::Session>> Client::ListSessions(int page_size) {
  std::vector<v1::Session> out;
  std::string token;
  do {
    absl::StatusOr<v1::ListSessionsResponse> page = ListSessionsPage(page_size, token);
    if (!page.ok()) return page.status();
    for (v1::Session& s : *page->mutable_sessions()) out.push_back(std::move(s));
    if (!page->next_page_token().empty() && page->next_page_token() == token) {
      return absl::InternalError("the server answered a page token with itself");
    }
    token = page->next_page_token();
  } while (!token.empty());
  return out;
}

absl::Status Client::DeleteSession(const std::string& session_id) {
  grpc::ClientContext context;
  Prepare(context, session_id, options_.deadline);
  v1::DeleteSessionRequest request;
  request.set_session_id(session_id);
  v1::DeleteSessionResponse response;
  return FromGrpcStatus(stub_->DeleteSession(&context, request, &response));
}

absl::StatusOr<v1::Robot> Client::CreateRobot(const v1::CreateRobotRequest& request) {
  grpc::ClientContext context;
  Prepare(context, request.session_id(), options_.session_deadline);
  v1::Robot response;
  absl::Status s = FromGrpcStatus(stub_->CreateRobot(&context, request, &response));
  if (!s.ok()) return s;
  return response;
}

absl::StatusOr<v1::Robot> Client::GetRobot(const std::string& session_id,
                                           const std::string& robot_id) {
  grpc::ClientContext context;
  Prepare(context, session_id, options_.deadline);
  v1::GetRobotRequest request;
  request.set_session_id(session_id);
  request.set_robot_id(robot_id);
  v1::Robot response;
  absl::Status s = FromGrpcStatus(stub_->GetRobot(&context, request, &response));
  if (!s.ok()) return s;
  return response;
}

absl::StatusOr<v1::ListRobotsResponse> Client::ListRobotsPage(
    const std::string& session_id, int page_size, const std::string& page_token) {
  grpc::ClientContext context;
  Prepare(context, session_id, options_.deadline);
  v1::ListRobotsRequest request;
  request.set_session_id(session_id);
  request.set_page_size(page_size);
  request.set_page_token(page_token);
  v1::ListRobotsResponse response;
  absl::Status s = FromGrpcStatus(stub_->ListRobots(&context, request, &response));
  if (!s.ok()) return s;
  return response;
}

absl::StatusOr<std::vector<v1::Robot>> Client::ListRobots(const std::string& session_id,
                                                          int page_size) {
  std::vector<v1::Robot> out;
  std::string token;
  do {
    absl::StatusOr<v1::ListRobotsResponse> page =
        ListRobotsPage(session_id, page_size, token);
    if (!page.ok()) return page.status();
    for (v1::Robot& r : *page->mutable_robots()) out.push_back(std::move(r));
    if (!page->next_page_token().empty() && page->next_page_token() == token) {
      return absl::InternalError("the server answered a page token with itself");
    }
    token = page->next_page_token();
  } while (!token.empty());
  return out;
}

absl::Status Client::DeleteRobot(const std::string& session_id,
                                 const std::string& robot_id) {
  grpc::ClientContext context;
  Prepare(context, session_id, options_.deadline);
  v1::DeleteRobotRequest request;
  request.set_session_id(session_id);
  request.set_robot_id(robot_id);
  v1::DeleteRobotResponse response;
  return FromGrpcStatus(stub_->DeleteRobot(&context, request, &response));
}

absl::StatusOr<v1::ActionResponse> Client::GetAction(
    const v1::GetActionRequest& request) {
  grpc::ClientContext context;
  // The first update after a restart may rebuild the session's solution.
  Prepare(context, request.session_id(), options_.session_deadline);
  v1::ActionResponse response;
  absl::Status s = FromGrpcStatus(stub_->GetAction(&context, request, &response));
  if (!s.ok()) return s;
  return response;
}

std::unique_ptr<ActionStream> Client::OpenActionStream(const std::string& session_id) {
  auto stream = std::make_unique<ActionStream>();
  Prepare(stream->context_, session_id, options_.session_deadline);
  stream->rw_ = stub_->StreamActions(&stream->context_);
  return stream;
}

std::unique_ptr<ActionBatchStream> Client::OpenActionBatchStream(
    const std::string& session_id) {
  auto stream = std::make_unique<ActionBatchStream>();
  Prepare(stream->context_, session_id, options_.session_deadline);
  stream->rw_ = stub_->StreamActionBatches(&stream->context_);
  return stream;
}

absl::StatusOr<v1::ExportAutomatonResponse> Client::ExportAutomaton(
    const std::string& session_id, v1::ExportFormat format) {
  grpc::ClientContext context;
  Prepare(context, session_id, options_.deadline);
  v1::ExportAutomatonRequest request;
  request.set_session_id(session_id);
  request.set_format(format);
  v1::ExportAutomatonResponse response;
  absl::Status s = FromGrpcStatus(stub_->ExportAutomaton(&context, request, &response));
  if (!s.ok()) return s;
  return response;
}

absl::StatusOr<v1::CompareOutcomesResponse> Client::CompareOutcomes(
    const v1::CompareOutcomesRequest& request) {
  grpc::ClientContext context;
  Prepare(context, request.session_id(), options_.deadline);
  v1::CompareOutcomesResponse response;
  absl::Status s = FromGrpcStatus(stub_->CompareOutcomes(&context, request, &response));
  if (!s.ok()) return s;
  return response;
}

absl::StatusOr<v1::ServerStatus> Client::GetServerStatus() {
  grpc::ClientContext context;
  Prepare(context, "", options_.deadline);
  v1::ServerStatus response;
  absl::Status s = FromGrpcStatus(
      stub_->GetServerStatus(&context, v1::GetServerStatusRequest(), &response));
  if (!s.ok()) return s;
  return response;
}

}  // namespace opportune::client
