#include "server/undecodable_request.h"

#include <string>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "proto/status_details.h"

namespace opportune::server {
namespace {

using grpc::experimental::InterceptionHookPoints;

class UndecodableRequestInterceptor final : public grpc::experimental::Interceptor {
 public:
  explicit UndecodableRequestInterceptor(grpc::experimental::ServerRpcInfo* info)
      : method_(info->method() == nullptr ? "" : info->method()) {}

  void Intercept(grpc::experimental::InterceptorBatchMethods* methods) override {
    if (methods->QueryInterceptionHookPoint(InterceptionHookPoints::PRE_SEND_STATUS)) {
      const grpc::Status status = methods->GetSendStatus();
      // gRPC's own decoding failure; every status of ours has a message.
      if (status.error_code() == grpc::StatusCode::INTERNAL &&
          status.error_message().empty() && status.error_details().empty()) {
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
  std::string method_;
};

class Factory final : public grpc::experimental::ServerInterceptorFactoryInterface {
 public:
  grpc::experimental::Interceptor* CreateServerInterceptor(
      grpc::experimental::ServerRpcInfo* info) override {
    return new UndecodableRequestInterceptor(info);
  }
};

}  // namespace

std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>
UndecodableRequestInterceptorFactory() {
  return std::make_unique<Factory>();
}

}  // namespace opportune::server
