//! `Lcm::from_env` reads `LCM_DEFAULT_URL`. Its own test binary with a single test, because the
//! environment is process-wide (no other test can race the `set_var` calls). memq URLs only:
//! nothing here opens a socket.

use lcm::{Error, Lcm, LcmUrl, UrlError};

#[test]
fn from_env_honours_lcm_default_url() {
    // SAFETY: this binary runs exactly one test, so no other thread reads the environment.
    unsafe { std::env::set_var("LCM_DEFAULT_URL", "memq://from-env") };
    let lcm = Lcm::from_env().unwrap();
    assert_eq!(
        lcm.url(),
        &LcmUrl::Memq {
            name: "from-env".into()
        }
    );

    // SAFETY: as above.
    unsafe { std::env::set_var("LCM_DEFAULT_URL", "udpm://239.255.76.67:7667?tll=0") };
    match Lcm::from_env() {
        Err(Error::Url(UrlError::UnknownOption { option })) => assert_eq!(option, "tll"),
        other => panic!("a typo in LCM_DEFAULT_URL must be refused, got {other:?}"),
    }
}
