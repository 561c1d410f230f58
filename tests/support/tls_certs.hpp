// Throwaway certificates for the TLS tests, made at test time with OpenSSL's C API (no
// `openssl` command needed): a CA, a server certificate it signs (for 127.0.0.1 and
// localhost), a client certificate it signs, a second, unrelated CA with a client certificate
// of its own, and a key that matches nothing. EC P-256 keys: quick to make.
#pragma once

#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/x509.h>
#include <openssl/x509v3.h>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>

namespace musel::fixtures {

struct test_pki {
  std::filesystem::path ca;           // the CA's certificate
  std::filesystem::path server_cert;  // signed by ca, for 127.0.0.1, ::1 and localhost
  std::filesystem::path server_key;
  std::filesystem::path client_cert;  // signed by ca, CN robot-7
  std::filesystem::path client_key;
  std::filesystem::path wrong_ca;           // another CA, which signed neither of the above
  std::filesystem::path wrong_client_cert;  // signed by wrong_ca
  std::filesystem::path wrong_client_key;
  std::filesystem::path other_key;  // a key of no certificate here
};

namespace tls_detail {
struct key_free {
  void operator()(EVP_PKEY* k) const { EVP_PKEY_free(k); }
};
struct cert_free {
  void operator()(X509* x) const { X509_free(x); }
};
using key_ptr = std::unique_ptr<EVP_PKEY, key_free>;
using cert_ptr = std::unique_ptr<X509, cert_free>;

inline key_ptr new_key() {
  key_ptr k(EVP_EC_gen("P-256"));
  if (!k) throw std::runtime_error("test_pki: cannot make a key");
  return k;
}

inline void add_ext(X509* cert, X509* issuer, int nid, const char* value) {
  X509V3_CTX ctx;
  X509V3_set_ctx_nodb(&ctx);
  X509V3_set_ctx(&ctx, issuer, cert, nullptr, nullptr, 0);
  X509_EXTENSION* ext = X509V3_EXT_conf_nid(nullptr, &ctx, nid, value);
  if (!ext) throw std::runtime_error("test_pki: bad extension");
  X509_add_ext(cert, ext, -1);
  X509_EXTENSION_free(ext);
}

// A certificate for `key` named `cn`, signed by issuer_key (self-signed when issuer is null).
inline cert_ptr new_cert(EVP_PKEY* key, const char* cn, X509* issuer, EVP_PKEY* issuer_key, bool ca,
                         const char* san, long serial) {
  cert_ptr x(X509_new());
  X509_set_version(x.get(), 2);
  ASN1_INTEGER_set(X509_get_serialNumber(x.get()), serial);
  X509_gmtime_adj(X509_getm_notBefore(x.get()), -3600);
  X509_gmtime_adj(X509_getm_notAfter(x.get()), 7L * 24 * 3600);
  X509_set_pubkey(x.get(), key);
  X509_NAME* name = X509_get_subject_name(x.get());
  X509_NAME_add_entry_by_txt(name, "O", MBSTRING_ASC,
                             reinterpret_cast<const unsigned char*>("musel tests"), -1, -1, 0);
  X509_NAME_add_entry_by_txt(name, "CN", MBSTRING_ASC, reinterpret_cast<const unsigned char*>(cn),
                             -1, -1, 0);
  X509* signer = issuer ? issuer : x.get();
  X509_set_issuer_name(x.get(), X509_get_subject_name(signer));
  if (ca) {
    add_ext(x.get(), signer, NID_basic_constraints, "critical,CA:TRUE");
    add_ext(x.get(), signer, NID_key_usage, "critical,keyCertSign,cRLSign");
  } else {
    add_ext(x.get(), signer, NID_basic_constraints, "CA:FALSE");
    add_ext(x.get(), signer, NID_key_usage, "critical,digitalSignature");
  }
  if (san) add_ext(x.get(), signer, NID_subject_alt_name, san);
  if (!X509_sign(x.get(), issuer_key ? issuer_key : key, EVP_sha256()))
    throw std::runtime_error("test_pki: cannot sign");
  return x;
}

inline void write_cert(const std::filesystem::path& file, X509* x) {
  std::FILE* f = std::fopen(file.c_str(), "w");
  if (!f || !PEM_write_X509(f, x))
    throw std::runtime_error("test_pki: cannot write " + file.string());
  std::fclose(f);
}

inline void write_key(const std::filesystem::path& file, EVP_PKEY* k) {
  std::FILE* f = std::fopen(file.c_str(), "w");
  if (!f || !PEM_write_PrivateKey(f, k, nullptr, nullptr, 0, nullptr, nullptr))
    throw std::runtime_error("test_pki: cannot write " + file.string());
  std::fclose(f);
  std::filesystem::permissions(
      file, std::filesystem::perms::owner_read | std::filesystem::perms::owner_write);
}
}  // namespace tls_detail

// Makes the files in `dir` (which must exist).
inline test_pki make_test_pki(const std::filesystem::path& dir) {
  using namespace tls_detail;
  test_pki p{dir / "ca.pem",           dir / "server.pem",       dir / "server.key",
             dir / "client.pem",       dir / "client.key",       dir / "wrong-ca.pem",
             dir / "wrong-client.pem", dir / "wrong-client.key", dir / "other.key"};
  key_ptr ca_key = new_key(), server_key = new_key(), client_key = new_key(), wrong_key = new_key(),
          wrong_client_key = new_key(), other = new_key();
  cert_ptr ca = new_cert(ca_key.get(), "musel test CA", nullptr, nullptr, true, nullptr, 1);
  cert_ptr server = new_cert(server_key.get(), "dcm.test", ca.get(), ca_key.get(), false,
                             "IP:127.0.0.1,IP:::1,DNS:localhost", 2);
  cert_ptr client =
      new_cert(client_key.get(), "robot-7", ca.get(), ca_key.get(), false, nullptr, 3);
  cert_ptr wrong = new_cert(wrong_key.get(), "some other CA", nullptr, nullptr, true, nullptr, 4);
  cert_ptr wrong_client =
      new_cert(wrong_client_key.get(), "intruder", wrong.get(), wrong_key.get(), false, nullptr, 5);
  write_cert(p.ca, ca.get());
  write_cert(p.server_cert, server.get());
  write_key(p.server_key, server_key.get());
  write_cert(p.client_cert, client.get());
  write_key(p.client_key, client_key.get());
  write_cert(p.wrong_ca, wrong.get());
  write_cert(p.wrong_client_cert, wrong_client.get());
  write_key(p.wrong_client_key, wrong_client_key.get());
  write_key(p.other_key, other.get());
  return p;
}

}  // namespace musel::fixtures
