//! The protocol on a pseudo-terminal (`daemon.pty_link`), for senders that
//! only open serial ports: kerfd opens a pty pair (raw mode: no echo, no line
//! editing, no CR/LF translation, no signals), links the slave's path at
//! `pty_link` and serves the master like one more connection. kerfd keeps
//! the slave open itself, so senders may open and close the link as they
//! like; the connection lives as long as kerfd.

use std::io;
use std::os::fd::OwnedFd;
use std::os::unix::fs::OpenOptionsExt as _;
use std::path::{Path, PathBuf};
use std::pin::Pin;
use std::task::{Context, Poll, ready};

use tokio::io::unix::AsyncFd;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};

/// The master side of a pty pair, non-blocking, for tokio.
pub struct PtyMaster {
    fd: AsyncFd<OwnedFd>,
    /// Held open so the master never sees EIO when no sender has the link open.
    _slave: OwnedFd,
    /// The slave's path (`/dev/pts/N`).
    pub slave_path: PathBuf,
}

impl PtyMaster {
    /// Opens a pair in raw mode.
    pub fn open() -> io::Result<Self> {
        use rustix::fs::OFlags;
        use rustix::pty::OpenptFlags;
        use rustix::termios::OptionalActions;
        let master = rustix::pty::openpt(OpenptFlags::RDWR | OpenptFlags::NOCTTY)?;
        rustix::pty::grantpt(&master)?;
        rustix::pty::unlockpt(&master)?;
        let slave_path = PathBuf::from(
            rustix::pty::ptsname(&master, Vec::new())?
                .to_string_lossy()
                .into_owned(),
        );
        let slave: OwnedFd = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .custom_flags(OFlags::NOCTTY.bits() as i32)
            .open(&slave_path)?
            .into();
        let mut t = rustix::termios::tcgetattr(&slave)?;
        t.make_raw();
        rustix::termios::tcsetattr(&slave, OptionalActions::Now, &t)?;
        let flags = rustix::fs::fcntl_getfl(&master)?;
        rustix::fs::fcntl_setfl(&master, flags | OFlags::NONBLOCK)?;
        // SAFETY: the AsyncFd owns the OwnedFd, which stays open until it is
        // dropped (tokio's register is unsafe for descriptors it does not own).
        let fd = unsafe { AsyncFd::register(master) }.map_err(io::Error::from)?;
        Ok(Self {
            fd,
            _slave: slave,
            slave_path,
        })
    }
}

/// Points `link` at `target`, replacing an old link (never a regular file).
pub fn link(target: &Path, link: &Path) -> io::Result<()> {
    if let Ok(meta) = std::fs::symlink_metadata(link) {
        if !meta.file_type().is_symlink() {
            return Err(io::Error::new(
                io::ErrorKind::AlreadyExists,
                format!("{} exists and is not a symbolic link", link.display()),
            ));
        }
        std::fs::remove_file(link)?;
    }
    std::os::unix::fs::symlink(target, link)
}

impl AsyncRead for PtyMaster {
    fn poll_read(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        loop {
            let mut guard = ready!(self.fd.poll_read_ready(cx))?;
            let unfilled = buf.initialize_unfilled();
            let r =
                guard.try_io(|fd| rustix::io::read(fd, &mut *unfilled).map_err(io::Error::from));
            match r {
                Ok(Ok(n)) => {
                    buf.advance(n);
                    return Poll::Ready(Ok(()));
                }
                Ok(Err(e)) => return Poll::Ready(Err(e)),
                Err(_would_block) => continue,
            }
        }
    }
}

impl AsyncWrite for PtyMaster {
    fn poll_write(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        data: &[u8],
    ) -> Poll<io::Result<usize>> {
        loop {
            let mut guard = ready!(self.fd.poll_write_ready(cx))?;
            let r = guard.try_io(|fd| rustix::io::write(fd, data).map_err(io::Error::from));
            match r {
                Ok(result) => return Poll::Ready(result),
                Err(_would_block) => continue,
            }
        }
    }

    fn poll_flush(self: Pin<&mut Self>, _cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Poll::Ready(Ok(()))
    }

    fn poll_shutdown(self: Pin<&mut Self>, _cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Poll::Ready(Ok(()))
    }
}
