#pragma once
// TLS contexts for the DCM's server and client (Asio's SSL over OpenSSL), built from PEM
// files with errors that name the file and the problem, and the text of a handshake's failure.
#include <asio/ssl.hpp>
#include <optional>
#include <string>
#include <system_error>

#include "musel/dcm/client.hpp"
#include "musel/dcm/server.hpp"

namespace musel::detail {

/// The one code path for plain and TLS links and connections: `f` gets the stream to read and
/// write, the SSL stream over `socket` when there is one, else the socket itself.
template <class Socket, class F>
void with_stream(std::optional<asio::ssl::stream<Socket&>>& tls, Socket& socket, F&& f) {
  if (tls)
    f(*tls);
  else
    f(socket);
}

/// The server's context: its certificate chain and key (checked to match), TLS 1.2 or later,
/// and with a client CA, client certificates required and verified. Throws std::runtime_error
/// naming the option and the file ("--tls-key k.pem: does not match the certificate of
/// --tls-cert c.pem").
asio::ssl::context server_tls_context(const dcm_tls_options& o);

/// The client's context: the CA to verify the server with, and an optional certificate and
/// key of its own. Throws std::runtime_error as server_tls_context.
asio::ssl::context client_tls_context(const tcp_link_tls& o);

/// Why a handshake failed, for people: OpenSSL's reason, and the certificate check's result
/// when that was the cause ("certificate verify failed: unable to get local issuer
/// certificate").
std::string tls_error_text(const std::error_code& ec, SSL* ssl);

/// The common name of the peer's certificate, "" without one.
std::string peer_certificate_name(SSL* ssl);

}  // namespace musel::detail
