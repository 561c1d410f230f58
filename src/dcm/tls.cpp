// TLS contexts from PEM files, with located errors (src/dcm/tls.hpp).
#include "dcm/tls.hpp"

#include <openssl/err.h>
#include <openssl/pem.h>
#include <openssl/ssl.h>
#include <openssl/x509.h>
#include <openssl/x509v3.h>

#include <fmt/format.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>
#include <stdexcept>

namespace musel::detail {

namespace {

// OpenSSL's queued errors as one line (and the queue emptied).
std::string openssl_errors() {
  std::string out;
  while (const unsigned long e = ERR_get_error()) {
    char buf[256];
    ERR_error_string_n(e, buf, sizeof buf);
    const char* reason = ERR_reason_error_string(e);
    if (!out.empty()) out += "; ";
    out += reason ? reason : buf;
  }
  return out.empty() ? std::string("unknown OpenSSL error") : out;
}

// The file exists, is a regular file and can be read; else a located error.
void require_readable(const std::string& option, const std::filesystem::path& file) {
  std::error_code ec;
  const auto status = std::filesystem::status(file, ec);
  if (ec || !std::filesystem::exists(status))
    throw std::runtime_error(fmt::format("{} {}: no such file", option, file.string()));
  if (!std::filesystem::is_regular_file(status))
    throw std::runtime_error(fmt::format("{} {}: not a regular file", option, file.string()));
  std::ifstream in(file);
  if (!in)
    throw std::runtime_error(
        fmt::format("{} {}: cannot read it: {}", option, file.string(), std::strerror(errno)));
}

struct file_closer {
  void operator()(std::FILE* f) const { std::fclose(f); }
};

// The number of certificates in a PEM file (0: none, or not PEM).
int count_certificates(const std::filesystem::path& file) {
  std::unique_ptr<std::FILE, file_closer> f(std::fopen(file.c_str(), "r"));
  if (!f) return 0;
  int n = 0;
  while (X509* x = PEM_read_X509(f.get(), nullptr, nullptr, nullptr)) {
    X509_free(x);
    ++n;
  }
  ERR_clear_error();  // the end of the file reads as an error
  return n;
}

void use_certificate_and_key(SSL_CTX* ctx, const std::string& cert_option,
                             const std::filesystem::path& cert, const std::string& key_option,
                             const std::filesystem::path& key) {
  require_readable(cert_option, cert);
  require_readable(key_option, key);
  ERR_clear_error();
  if (SSL_CTX_use_certificate_chain_file(ctx, cert.c_str()) != 1)
    throw std::runtime_error(fmt::format("{} {}: not a PEM certificate ({})", cert_option,
                                         cert.string(), openssl_errors()));
  if (SSL_CTX_use_PrivateKey_file(ctx, key.c_str(), SSL_FILETYPE_PEM) != 1) {
    const std::string why = openssl_errors();
    if (why.find("values mismatch") != std::string::npos ||
        why.find("key values mismatch") != std::string::npos)
      throw std::runtime_error(fmt::format("{} {}: does not match the certificate of {} {}",
                                           key_option, key.string(), cert_option, cert.string()));
    throw std::runtime_error(fmt::format("{} {}: not an unencrypted PEM private key ({})",
                                         key_option, key.string(), why));
  }
  if (SSL_CTX_check_private_key(ctx) != 1) {
    ERR_clear_error();
    throw std::runtime_error(fmt::format("{} {}: does not match the certificate of {} {}",
                                         key_option, key.string(), cert_option, cert.string()));
  }
}

void load_ca(SSL_CTX* ctx, const std::string& option, const std::filesystem::path& ca) {
  require_readable(option, ca);
  if (count_certificates(ca) == 0)
    throw std::runtime_error(
        fmt::format("{} {}: no PEM certificate in it (a CA file holds -----BEGIN "
                    "CERTIFICATE----- blocks)",
                    option, ca.string()));
  ERR_clear_error();
  if (SSL_CTX_load_verify_locations(ctx, ca.c_str(), nullptr) != 1)
    throw std::runtime_error(
        fmt::format("{} {}: cannot use it as a CA ({})", option, ca.string(), openssl_errors()));
}

void modern_only(asio::ssl::context& c) {
  c.set_options(asio::ssl::context::default_workarounds | asio::ssl::context::no_sslv2 |
                asio::ssl::context::no_sslv3 | asio::ssl::context::no_tlsv1 |
                asio::ssl::context::no_tlsv1_1 | asio::ssl::context::single_dh_use);
  SSL_CTX_set_min_proto_version(c.native_handle(), TLS1_2_VERSION);
}

}  // namespace

asio::ssl::context server_tls_context(const dcm_tls_options& o) {
  if (o.cert_file.empty()) throw std::runtime_error("--tls-key needs --tls-cert FILE");
  if (o.key_file.empty()) throw std::runtime_error("--tls-cert needs --tls-key FILE");
  asio::ssl::context c(asio::ssl::context::tls_server);
  modern_only(c);
  use_certificate_and_key(c.native_handle(), "--tls-cert", o.cert_file, "--tls-key", o.key_file);
  if (!o.client_ca_file.empty()) {
    load_ca(c.native_handle(), "--tls-client-ca", o.client_ca_file);
    if (STACK_OF(X509_NAME)* names = SSL_load_client_CA_file(o.client_ca_file.c_str()))
      SSL_CTX_set_client_CA_list(c.native_handle(), names);
    ERR_clear_error();
    c.set_verify_mode(asio::ssl::verify_peer | asio::ssl::verify_fail_if_no_peer_cert);
  } else {
    c.set_verify_mode(asio::ssl::verify_none);
  }
  return c;
}

asio::ssl::context client_tls_context(const tcp_link_tls& o) {
  if (o.ca_file.empty())
    throw std::runtime_error("TLS needs the CA that signed the DCM's certificate (--tls-ca FILE)");
  if (o.cert_file.empty() != o.key_file.empty())
    throw std::runtime_error(o.cert_file.empty() ? "--tls-key needs --tls-cert FILE"
                                                 : "--tls-cert needs --tls-key FILE");
  asio::ssl::context c(asio::ssl::context::tls_client);
  modern_only(c);
  load_ca(c.native_handle(), "--tls-ca", o.ca_file);
  if (!o.cert_file.empty())
    use_certificate_and_key(c.native_handle(), "--tls-cert", o.cert_file, "--tls-key", o.key_file);
  c.set_verify_mode(asio::ssl::verify_peer);
  return c;
}

std::string tls_error_text(const std::error_code& ec, SSL* ssl) {
  std::string text = ec.message();
  if (ec.category() == asio::error::get_ssl_category()) {
    const char* reason = ERR_reason_error_string(static_cast<unsigned long>(ec.value()));
    if (reason) text = reason;
  }
  if (ec == asio::error::eof || ec == asio::ssl::error::stream_truncated)
    text = "the peer closed the connection during the handshake";
  if (ssl) {
    const long v = SSL_get_verify_result(ssl);
    if (v != X509_V_OK) text += fmt::format(": {}", X509_verify_cert_error_string(v));
  }
  return text;
}

std::string peer_certificate_name(SSL* ssl) {
  if (!ssl) return {};
  X509* cert = SSL_get1_peer_certificate(ssl);
  if (!cert) return {};
  char name[256] = {0};
  const int n =
      X509_NAME_get_text_by_NID(X509_get_subject_name(cert), NID_commonName, name, sizeof name);
  X509_free(cert);
  return n > 0 ? std::string(name, static_cast<std::size_t>(n)) : std::string();
}

}  // namespace musel::detail
