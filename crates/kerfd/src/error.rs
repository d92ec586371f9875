//! kerfd's one error type.

/// Why kerfd could not start or serve.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The configuration cannot run a daemon (the message says why).
    #[error("{0}")]
    Config(String),
    /// `daemon.listen` is not a loopback address and `allow_remote` is false.
    #[error(
        "daemon.listen = {addr} is not a loopback address; the grbl protocol has no authentication: set daemon.allow_remote = true to serve it anyway"
    )]
    RemoteRefused { addr: String },
    #[error("{what}: {source}")]
    Io {
        what: String,
        #[source]
        source: std::io::Error,
    },
}

impl Error {
    pub(crate) fn io(what: impl Into<String>, source: std::io::Error) -> Self {
        Error::Io {
            what: what.into(),
            source,
        }
    }
}
