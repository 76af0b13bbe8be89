// gRPC answers a request it cannot decode (bytes that are no protobuf message of the
// method's type, or a string field holding invalid UTF-8) before any handler runs,
// with an empty message: INTERNAL on a synchronous method, UNIMPLEMENTED on a callback
// one (as if the method did not exist). That is the client's fault: this
// interceptor rewrites such a status as INVALID_ARGUMENT / BAD_REQUEST naming the
// method, with the usual details (proto/status_details.h). The action streams are not
// intercepted: gRPC answers nothing of its own for a stream message it cannot decode.
#ifndef OPPORTUNE_SERVER_UNDECODABLE_REQUEST_H_
#define OPPORTUNE_SERVER_UNDECODABLE_REQUEST_H_

#include <memory>

#include "grpcpp/support/server_interceptor.h"

namespace opportune::server {

std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>
UndecodableRequestInterceptorFactory();

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_UNDECODABLE_REQUEST_H_
