//! A raw serial line (8N1, no flow control) over termios, for the UT390B's UART and for pseudo-terminals.
//!
//! Only the standard `tcsetattr` calls are used (no `termios2` ioctls), so the same code runs on the
//! BeagleBone's kernel and under qemu-user, which lacks the newer ioctls.

use nix::poll::{poll, PollFd, PollFlags, PollTimeout};
use nix::sys::termios::{self, BaudRate, ControlFlags, SetArg, SpecialCharacterIndices};
use std::fs::{File, OpenOptions};
use std::io::{self, Read, Write};
use std::os::fd::{AsFd, OwnedFd};
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;
use std::time::Duration;

/// A raw tty with a read timeout.
#[derive(Debug)]
pub struct Tty {
    file: File,
    timeout: Duration,
}

fn baud(b: u32) -> io::Result<BaudRate> {
    Ok(match b {
        9600 => BaudRate::B9600,
        19200 => BaudRate::B19200,
        38400 => BaudRate::B38400,
        57600 => BaudRate::B57600,
        115_200 => BaudRate::B115200,
        230_400 => BaudRate::B230400,
        460_800 => BaudRate::B460800,
        500_000 => BaudRate::B500000,
        921_600 => BaudRate::B921600,
        _ => {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("unsupported baud rate {b}"),
            ))
        }
    })
}

fn make_raw(fd: &impl AsFd, rate: u32) -> io::Result<()> {
    let mut t = termios::tcgetattr(fd).map_err(io::Error::from)?;
    termios::cfmakeraw(&mut t);
    t.control_flags |= ControlFlags::CLOCAL | ControlFlags::CREAD | ControlFlags::CS8;
    t.control_flags &= !(ControlFlags::CSTOPB | ControlFlags::PARENB | ControlFlags::CRTSCTS);
    t.control_chars[SpecialCharacterIndices::VMIN as usize] = 0;
    t.control_chars[SpecialCharacterIndices::VTIME as usize] = 0;
    // The rate goes into the CBAUD bits of c_cflag, which is what the kernel's TCSETS reads. (glibc's
    // cfsetspeed is a versioned symbol that a static armhf link cannot resolve.)
    let b = baud(rate)? as nix::libc::tcflag_t;
    t.control_flags &= !ControlFlags::CBAUD;
    t.control_flags |= ControlFlags::from_bits_retain(b);
    termios::tcsetattr(fd, SetArg::TCSANOW, &t).map_err(io::Error::from)?;
    termios::tcflush(fd, termios::FlushArg::TCIOFLUSH).map_err(io::Error::from)?;
    Ok(())
}

impl Tty {
    /// Opens a serial device or pseudo-terminal, raw 8N1 at `rate` baud, reads timing out after `timeout`.
    ///
    /// # Errors
    /// The OS error (ENOENT: no such device; EACCES: not in group dialout).
    pub fn open(path: &Path, rate: u32, timeout: Duration) -> io::Result<Self> {
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .custom_flags(libc_flags())
            .open(path)?;
        make_raw(&file, rate)?;
        Ok(Tty { file, timeout })
    }

    /// Wraps an open descriptor (e.g. a pty master), making it raw.
    ///
    /// # Errors
    /// The OS error.
    pub fn from_fd(fd: OwnedFd, rate: u32, timeout: Duration) -> io::Result<Self> {
        let file = File::from(fd);
        let _ = make_raw(&file, rate); // a pty master may refuse termios; it is raw enough then
        let flags =
            nix::fcntl::fcntl(&file, nix::fcntl::FcntlArg::F_GETFL).map_err(io::Error::from)?;
        let flags = nix::fcntl::OFlag::from_bits_truncate(flags) | nix::fcntl::OFlag::O_NONBLOCK;
        nix::fcntl::fcntl(&file, nix::fcntl::FcntlArg::F_SETFL(flags)).map_err(io::Error::from)?;
        Ok(Tty { file, timeout })
    }

    fn wait(&self, flags: PollFlags) -> io::Result<bool> {
        let ms = self.timeout.as_millis().min(u16::MAX as u128) as u16;
        let mut fds = [PollFd::new(self.file.as_fd(), flags)];
        let n = poll(&mut fds, PollTimeout::from(ms)).map_err(io::Error::from)?;
        Ok(n > 0)
    }
}

fn libc_flags() -> i32 {
    (nix::fcntl::OFlag::O_NOCTTY | nix::fcntl::OFlag::O_NONBLOCK).bits()
}

impl Read for Tty {
    /// Waits up to the timeout for data; `TimedOut` when none came.
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if !self.wait(PollFlags::POLLIN)? {
            return Err(io::Error::new(io::ErrorKind::TimedOut, "no data"));
        }
        match self.file.read(buf) {
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                Err(io::Error::new(io::ErrorKind::TimedOut, "no data"))
            }
            r => r,
        }
    }
}

impl Write for Tty {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        loop {
            match self.file.write(buf) {
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                    if !self.wait(PollFlags::POLLOUT)? {
                        return Err(io::Error::new(io::ErrorKind::TimedOut, "line blocked"));
                    }
                }
                r => return r,
            }
        }
    }
    fn flush(&mut self) -> io::Result<()> {
        self.file.flush()
    }
}

/// A new pseudo-terminal pair: the master as a [`Tty`], and the path of the slave to open.
///
/// # Errors
/// The OS error.
pub fn pty_pair(timeout: Duration) -> io::Result<(Tty, String)> {
    let r = nix::pty::openpty(None, None).map_err(io::Error::from)?;
    make_raw(&r.slave, 115_200)?;
    let path = nix::unistd::ttyname(&r.slave).map_err(io::Error::from)?;
    let master = Tty::from_fd(r.master, 115_200, timeout)?;
    // Keep the slave open until the master is dropped would hold the line; closing it is fine on
    // Linux: the pty lives while its master is open, and the driver opens the slave by path.
    drop(r.slave);
    Ok((master, path.to_string_lossy().into_owned()))
}
