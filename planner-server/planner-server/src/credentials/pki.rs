//! The fleet's certificate authority and the certificates it signs (with rcgen): one for the
//! router, valid for the names clients dial, and one client certificate per role whose common
//! name is the role's user name, which the access control matches.

use super::CredentialsError;
use proto::keys::Keys;

/// A certificate and its private key, PEM.
#[derive(Clone, Debug)]
pub struct Pem {
    pub cert: String,
    pub key: String,
}

/// The fleet's certificate authority.
pub struct Authority {
    issuer: rcgen::Issuer<'static, rcgen::KeyPair>,
    pem: Pem,
}

impl std::fmt::Debug for Authority {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Authority").finish_non_exhaustive()
    }
}

fn cert_error(who: &str) -> impl Fn(rcgen::Error) -> CredentialsError + '_ {
    move |e| CredentialsError::Certificate {
        who: who.to_string(),
        reason: e.to_string(),
    }
}

fn validity(params: &mut rcgen::CertificateParams, valid_days: u32) {
    let now = time::OffsetDateTime::now_utc();
    // An hour back, for clocks a little behind the one that made it.
    params.not_before = now - time::Duration::hours(1);
    params.not_after = now + time::Duration::days(i64::from(valid_days));
}

impl Authority {
    /// A new CA, named after the fleet.
    pub fn generate(keys: &Keys, valid_days: u32) -> Result<Self, CredentialsError> {
        let who = "the certificate authority";
        let key = rcgen::KeyPair::generate().map_err(cert_error(who))?;
        let mut params =
            rcgen::CertificateParams::new(Vec::<String>::new()).map_err(cert_error(who))?;
        params.is_ca = rcgen::IsCa::Ca(rcgen::BasicConstraints::Constrained(0));
        params.distinguished_name.push(
            rcgen::DnType::CommonName,
            format!("{} fleet CA", keys.prefix()),
        );
        params.key_usages = vec![
            rcgen::KeyUsagePurpose::KeyCertSign,
            rcgen::KeyUsagePurpose::CrlSign,
        ];
        validity(&mut params, valid_days);
        let cert = params.self_signed(&key).map_err(cert_error(who))?;
        let pem = Pem {
            cert: cert.pem(),
            key: key.serialize_pem(),
        };
        Ok(Self {
            issuer: rcgen::Issuer::new(params, key),
            pem,
        })
    }

    /// The CA written by an earlier run, to sign a rotated robot's new certificate.
    pub fn load(pem: Pem) -> Result<Self, CredentialsError> {
        let who = "the certificate authority";
        let key = rcgen::KeyPair::from_pem(&pem.key).map_err(cert_error(who))?;
        let issuer = rcgen::Issuer::from_ca_cert_pem(&pem.cert, key).map_err(cert_error(who))?;
        Ok(Self { issuer, pem })
    }

    pub fn pem(&self) -> &Pem {
        &self.pem
    }

    /// A certificate for `common_name`, valid for the names in `hosts` (the router's), for
    /// server or client authentication.
    pub fn issue(
        &self,
        common_name: &str,
        hosts: &[String],
        valid_days: u32,
    ) -> Result<Pem, CredentialsError> {
        let key = rcgen::KeyPair::generate().map_err(cert_error(common_name))?;
        let mut params =
            rcgen::CertificateParams::new(hosts.to_vec()).map_err(cert_error(common_name))?;
        params
            .distinguished_name
            .push(rcgen::DnType::CommonName, common_name);
        params.key_usages = vec![rcgen::KeyUsagePurpose::DigitalSignature];
        params.extended_key_usages = if hosts.is_empty() {
            vec![rcgen::ExtendedKeyUsagePurpose::ClientAuth]
        } else {
            vec![rcgen::ExtendedKeyUsagePurpose::ServerAuth]
        };
        validity(&mut params, valid_days);
        let cert = params
            .signed_by(&key, &self.issuer)
            .map_err(cert_error(common_name))?;
        Ok(Pem {
            cert: cert.pem(),
            key: key.serialize_pem(),
        })
    }
}
