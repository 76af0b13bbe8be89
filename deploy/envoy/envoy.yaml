# Envoy in front of the replicas in a cluster: HTTP/2 (gRPC) routed with a ring hash on
# the x-opportune-session header the clients send, over every pod of the headless
# Service (STRICT_DNS), with gRPC health checks so draining pods leave the ring.
static_resources:
  listeners:
    - name: grpc
      address: {socket_address: {address: 0.0.0.0, port_value: 8080}}
      filter_chains:
        - filters:
            - name: envoy.filters.network.http_connection_manager
              typed_config:
                "@type": type.googleapis.com/envoy.extensions.filters.network.http_connection_manager.v3.HttpConnectionManager
                stat_prefix: opportune
                codec_type: AUTO
                stream_idle_timeout: 3600s
                route_config:
                  virtual_hosts:
                    - name: opportune
                      domains: ["*"]
                      routes:
                        - match: {prefix: "/"}
                          route:
                            cluster: opportune
                            timeout: 0s  # action streams are long-lived
                            hash_policy:
                              - header: {header_name: x-opportune-session}
                            retry_policy:
                              retry_on: connect-failure,refused-stream,unavailable
                              num_retries: 2
                http_filters:
                  - name: envoy.filters.http.router
                    typed_config:
                      "@type": type.googleapis.com/envoy.extensions.filters.http.router.v3.Router
  clusters:
    - name: opportune
      type: STRICT_DNS
      dns_lookup_family: V4_ONLY
      lb_policy: RING_HASH
      ring_hash_lb_config: {minimum_ring_size: 1024}
      typed_extension_protocol_options:
        envoy.extensions.upstreams.http.v3.HttpProtocolOptions:
          "@type": type.googleapis.com/envoy.extensions.upstreams.http.v3.HttpProtocolOptions
          explicit_http_config: {http2_protocol_options: {}}
      health_checks:
        - timeout: 1s
          interval: 5s
          unhealthy_threshold: 2
          healthy_threshold: 1
          grpc_health_check: {}
      load_assignment:
        cluster_name: opportune
        endpoints:
          - lb_endpoints:
              - endpoint:
                  address:
                    socket_address: {address: opportune.default.svc.cluster.local, port_value: 50051}
