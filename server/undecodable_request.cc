#include "server/undecodable_request.h"

#include <string>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "google/protobuf/descriptor.h"
#include "proto/status_details.h"

namespace opportune::server {
namespace {

using grpc::experimental::InterceptionHookPoints;

class UndecodableRequestInterceptor final : public grpc::experimental::Interceptor {
 public:
  explicit UndecodableRequestInterceptor(grpc::experimental::ServerRpcInfo* info)
      : method_(info->method() == nullptr ? "" : info->method()),
        known_(IsServiceMethod(method_)) {}

  void Intercept(grpc::experimental::InterceptorBatchMethods* methods) override {
    if (methods->QueryInterceptionHookPoint(InterceptionHookPoints::PRE_SEND_STATUS)) {
      const grpc::Status status = methods->GetSendStatus();
      // gRPC's own decoding failure; every status of ours has a message. A callback
      // method's is UNIMPLEMENTED, which for a method the server has means exactly
      // that (a method it lacks stays UNIMPLEMENTED).
      const bool undecoded =
          status.error_code() == grpc::StatusCode::INTERNAL ||
          (known_ && status.error_code() == grpc::StatusCode::UNIMPLEMENTED);
      if (undecoded && status.error_message().empty() && status.error_details().empty()) {
        methods->ModifySendStatus(rpc::ToGrpcStatus(rpc::WithReason(
            absl::InvalidArgumentError(absl::StrCat(
                "the request to ", method_,
                " could not be decoded: its bytes are no message of the method's "
                "request type, or a string field holds invalid UTF-8")),
            "BAD_REQUEST")));
      }
    }
    methods->Proceed();
  }

 private:
  // "/package.Service/Method" of a service in this binary's generated descriptors.
  static bool IsServiceMethod(const std::string& path) {
    const size_t slash = path.rfind('/');
    if (path.empty() || path[0] != '/' || slash == 0 || slash == std::string::npos) {
      return false;
    }
    const std::string service = path.substr(1, slash - 1);
    const std::string method = path.substr(slash + 1);
    const google::protobuf::ServiceDescriptor* descriptor =
        google::protobuf::DescriptorPool::generated_pool()->FindServiceByName(service);
    return descriptor != nullptr && descriptor->FindMethodByName(method) != nullptr;
  }

  std::string method_;
  bool known_;
};

// The action streams: gRPC sends no status of its own for a message of theirs it
// cannot decode (the read fails, and the stream's reactor finishes with its own
// status, which always has a message), so there is nothing to rewrite; an intercepted
// call would cost each of a stream's reads and writes a pass through the interceptor
// and, for each read, a second trip through the completion queue.
bool IsActionStream(const char* method) {
  return method != nullptr &&
         (absl::string_view(method) == "/opportune.v1.Planner/StreamActions" ||
          absl::string_view(method) == "/opportune.v1.Planner/StreamActionBatches");
}

class Factory final : public grpc::experimental::ServerInterceptorFactoryInterface {
 public:
  grpc::experimental::Interceptor* CreateServerInterceptor(
      grpc::experimental::ServerRpcInfo* info) override {
    if (IsActionStream(info->method())) return nullptr;  // no interceptor for the call
    return new UndecodableRequestInterceptor(info);
  }
};

}  // namespace

std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>
UndecodableRequestInterceptorFactory() {
  return std::make_unique<Factory>();
}

}  // namespace opportune::server
