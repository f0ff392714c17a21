//! A non-blocking UDP socket bound by policy: loopback unless the configuration says
//! otherwise, one datagram into the caller's fixed buffer, nothing allocated per
//! datagram, and a `poll`-based wait for callers off the hot path.
//!
//! A datagram longer than the buffer is not silently cut: [`Endpoint::recv`] reports its
//! length as sent (the kernel's `MSG_TRUNC`), and [`decode_received`] refuses it with the
//! error [`dsa_protocol::decode`] would give for the whole datagram, so a 57-byte
//! datagram whose first 56 bytes look like a `Command` is never taken for one.

use std::io;
use std::mem::MaybeUninit;
use std::net::{Ipv4Addr, Ipv6Addr, SocketAddr, SocketAddrV4, SocketAddrV6, UdpSocket};
use std::os::fd::{AsFd, AsRawFd, BorrowedFd};
use std::time::Duration;

use dsa_protocol::{decode, DecodeError, Frame, HEADER_LEN, MAX_FRAME_LEN};
use serde::{Deserialize, Serialize};

/// Where an [`Endpoint`] binds, as written in a configuration file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EndpointConfig {
    /// The local address, `ip:port`. Default `127.0.0.1:0`: loopback, a port the kernel
    /// picks. Port 0 always means "any free port".
    #[serde(default = "EndpointConfig::default_bind")]
    pub bind: SocketAddr,
    /// Whether `bind` may be an unspecified address (`0.0.0.0` or `::`), which listens on
    /// every interface of the machine. Default `false`: a bridge reaches its board over
    /// one named interface, and a test never needs more than loopback.
    #[serde(default)]
    pub allow_any_interface: bool,
}

impl EndpointConfig {
    fn default_bind() -> SocketAddr {
        SocketAddr::from((Ipv4Addr::LOCALHOST, 0))
    }

    /// Loopback on `port` (0: the kernel picks one), no other interface.
    pub fn loopback(port: u16) -> EndpointConfig {
        EndpointConfig {
            bind: SocketAddr::from((Ipv4Addr::LOCALHOST, port)),
            allow_any_interface: false,
        }
    }

    /// Refuses an unspecified `bind` unless `allow_any_interface` is set.
    pub fn validate(&self) -> Result<(), EndpointError> {
        if self.bind.ip().is_unspecified() && !self.allow_any_interface {
            return Err(EndpointError::AnyInterfaceRefused { bind: self.bind });
        }
        Ok(())
    }
}

impl Default for EndpointConfig {
    fn default() -> Self {
        EndpointConfig::loopback(0)
    }
}

/// Why [`Endpoint::bind`] failed.
#[derive(Debug, thiserror::Error)]
pub enum EndpointError {
    /// `bind` is `0.0.0.0` or `::` and `allow_any_interface` is false.
    #[error(
        "bind = {bind} listens on every interface; allowed: a specific address (such as \
         127.0.0.1:0), or set allow_any_interface = true"
    )]
    AnyInterfaceRefused {
        /// The refused address.
        bind: SocketAddr,
    },
    /// The kernel refused the address (in use, not one of this machine's, ...).
    #[error("cannot bind UDP socket to bind = {bind}: {source}")]
    Bind {
        /// The address asked for.
        bind: SocketAddr,
        /// The kernel's error.
        source: io::Error,
    },
    /// The socket could not be set up after binding (non-blocking mode, local address).
    #[error("cannot set up the UDP socket bound to {bind}: {source}")]
    Setup {
        /// The address asked for.
        bind: SocketAddr,
        /// The kernel's error.
        source: io::Error,
    },
}

/// A bound, non-blocking UDP socket.
#[derive(Debug)]
pub struct Endpoint {
    socket: UdpSocket,
    local: SocketAddr,
}

impl Endpoint {
    /// Binds by `config`'s policy ([`EndpointConfig::validate`]) and makes the socket
    /// non-blocking.
    pub fn bind(config: &EndpointConfig) -> Result<Endpoint, EndpointError> {
        config.validate()?;
        let bind = config.bind;
        let socket =
            UdpSocket::bind(bind).map_err(|source| EndpointError::Bind { bind, source })?;
        let setup = |source| EndpointError::Setup { bind, source };
        socket.set_nonblocking(true).map_err(setup)?;
        let local = socket.local_addr().map_err(setup)?;
        Ok(Endpoint { socket, local })
    }

    /// The address it is bound to (with the port the kernel picked for port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// The socket itself, for options this type does not cover.
    pub fn socket(&self) -> &UdpSocket {
        &self.socket
    }

    /// One datagram, if one is waiting: `Some((len, from))` with `len` the datagram's
    /// length *as sent*. When `len > MAX_FRAME_LEN` only its first `MAX_FRAME_LEN` bytes
    /// are in `buf` (no frame is that long: [`decode_received`] refuses it). `None` when
    /// nothing is waiting. No allocation, one system call.
    pub fn recv(&self, buf: &mut [u8; MAX_FRAME_LEN]) -> io::Result<Option<(usize, SocketAddr)>> {
        recv_into(&self.socket, buf)
    }

    /// As [`Endpoint::recv`], into a buffer of any length (the fault shim forwards
    /// datagrams it cannot decode, so it reads them whole).
    pub fn recv_into(&self, buf: &mut [u8]) -> io::Result<Option<(usize, SocketAddr)>> {
        recv_into(&self.socket, buf)
    }

    /// Sends one datagram; returns the bytes sent. `WouldBlock` (the send buffer is full)
    /// is returned as an error, not retried: a late datagram is worth less than a dropped
    /// one in a 25 µs loop.
    pub fn send_to(&self, datagram: &[u8], to: SocketAddr) -> io::Result<usize> {
        self.socket.send_to(datagram, to)
    }

    /// Encodes `frame` into `buf` and sends it to `to`; returns the bytes sent.
    pub fn send_frame(
        &self,
        frame: &Frame,
        buf: &mut [u8; MAX_FRAME_LEN],
        to: SocketAddr,
    ) -> io::Result<usize> {
        let datagram = dsa_protocol::encode(frame, buf)
            .map_err(|e| io::Error::new(io::ErrorKind::InvalidInput, e))?;
        self.socket.send_to(datagram, to)
    }

    /// Blocks until a datagram is waiting or `timeout` passes ([`wait_readable`]).
    pub fn wait_readable(&self, timeout: Duration) -> io::Result<bool> {
        wait_readable(self.socket.as_fd(), timeout)
    }
}

/// Decodes what [`Endpoint::recv`] put in `buf`: the same result as
/// [`dsa_protocol::decode`] of the whole datagram, also when it was longer than the
/// buffer (then, after the header checks, a `BodyLength` error with the true length).
pub fn decode_received(buf: &[u8; MAX_FRAME_LEN], len: usize) -> Result<Frame, DecodeError> {
    if len <= MAX_FRAME_LEN {
        return decode(&buf[..len]);
    }
    // The header checks see the same 12 bytes as in the whole datagram; past them the
    // whole datagram would fail on its body length, which no kind has this long.
    match decode(&buf[..]) {
        Ok(frame) => Err(too_long(frame.message.kind(), len)),
        Err(DecodeError::BodyLength { kind, .. }) | Err(DecodeError::Body { kind, .. }) => {
            Err(too_long(kind, len))
        }
        Err(header_error) => Err(header_error),
    }
}

fn too_long(kind: dsa_protocol::Kind, len: usize) -> DecodeError {
    DecodeError::BodyLength {
        kind,
        found: len - HEADER_LEN,
        expected: kind.body_len(),
    }
}

/// Blocks until `fd` is readable or `timeout` passes (`ppoll(2)`, nanosecond timeout).
/// `Ok(true)`: readable. `Ok(false)`: the timeout passed, or a signal interrupted the
/// wait (callers loop on their own deadline). For callers off the hot path, so that they
/// sleep instead of spinning.
pub fn wait_readable(fd: BorrowedFd<'_>, timeout: Duration) -> io::Result<bool> {
    let [ready] = wait_any_readable([fd], timeout)?;
    Ok(ready)
}

/// As [`wait_readable`] for several descriptors at once: which of them are readable
/// (all `false` on timeout or interruption).
pub fn wait_any_readable<const N: usize>(
    fds: [BorrowedFd<'_>; N],
    timeout: Duration,
) -> io::Result<[bool; N]> {
    let mut polls = fds.map(|fd| libc::pollfd {
        fd: fd.as_raw_fd(),
        events: libc::POLLIN,
        revents: 0,
    });
    let ts = libc::timespec {
        tv_sec: timeout.as_secs().min(i64::MAX as u64) as libc::time_t,
        tv_nsec: timeout.subsec_nanos() as libc::c_long,
    };
    // SAFETY: `polls` is a valid array of N pollfd for the duration of the call; the
    // timespec is valid; a null signal mask keeps the caller's mask (plain poll).
    let rc = unsafe { libc::ppoll(polls.as_mut_ptr(), N as libc::nfds_t, &ts, std::ptr::null()) };
    if rc < 0 {
        let err = io::Error::last_os_error();
        if err.kind() == io::ErrorKind::Interrupted {
            return Ok([false; N]);
        }
        return Err(err);
    }
    // POLLERR/POLLHUP count as readable: the next recv reports what happened.
    let ready = libc::POLLIN | libc::POLLERR | libc::POLLHUP;
    Ok(polls.map(|p| p.revents & ready != 0))
}

/// `recvfrom(2)` with `MSG_TRUNC`: the datagram's length as sent, whatever `buf` holds.
fn recv_into(socket: &UdpSocket, buf: &mut [u8]) -> io::Result<Option<(usize, SocketAddr)>> {
    let mut storage = MaybeUninit::<libc::sockaddr_storage>::zeroed();
    let mut addr_len = std::mem::size_of::<libc::sockaddr_storage>() as libc::socklen_t;
    // SAFETY: buf is valid for buf.len() writable bytes; storage is a zeroed
    // sockaddr_storage, large enough for any address, with its size in addr_len.
    let rc = unsafe {
        libc::recvfrom(
            socket.as_raw_fd(),
            buf.as_mut_ptr().cast(),
            buf.len(),
            libc::MSG_TRUNC | libc::MSG_DONTWAIT,
            storage.as_mut_ptr().cast(),
            &mut addr_len,
        )
    };
    if rc < 0 {
        let err = io::Error::last_os_error();
        return match err.kind() {
            io::ErrorKind::WouldBlock => Ok(None),
            _ => Err(err),
        };
    }
    // SAFETY: zero-initialised and possibly filled in by the kernel: valid either way.
    let storage = unsafe { storage.assume_init() };
    let from = socket_addr(&storage, addr_len).ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("recvfrom gave an address of family {}", storage.ss_family),
        )
    })?;
    Ok(Some((rc as usize, from)))
}

/// The `SocketAddr` of an IPv4 or IPv6 `sockaddr_storage`.
fn socket_addr(storage: &libc::sockaddr_storage, len: libc::socklen_t) -> Option<SocketAddr> {
    let len = len as usize;
    match i32::from(storage.ss_family) {
        libc::AF_INET if len >= std::mem::size_of::<libc::sockaddr_in>() => {
            // SAFETY: the family says it is a sockaddr_in, and it is that long.
            let a =
                unsafe { &*(storage as *const libc::sockaddr_storage).cast::<libc::sockaddr_in>() };
            let ip = Ipv4Addr::from(u32::from_be(a.sin_addr.s_addr));
            Some(SocketAddr::V4(SocketAddrV4::new(
                ip,
                u16::from_be(a.sin_port),
            )))
        }
        libc::AF_INET6 if len >= std::mem::size_of::<libc::sockaddr_in6>() => {
            // SAFETY: the family says it is a sockaddr_in6, and it is that long.
            let a = unsafe {
                &*(storage as *const libc::sockaddr_storage).cast::<libc::sockaddr_in6>()
            };
            let ip = Ipv6Addr::from(a.sin6_addr.s6_addr);
            Some(SocketAddr::V6(SocketAddrV6::new(
                ip,
                u16::from_be(a.sin6_port),
                u32::from_be(a.sin6_flowinfo),
                a.sin6_scope_id,
            )))
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dsa_protocol::{encode, Arm, Command, Kind, Message};
    use std::time::Instant;

    /// Watchdog against a hang, never a performance bound.
    const WATCHDOG: Duration = Duration::from_secs(5);

    fn recv_within(ep: &Endpoint, buf: &mut [u8; MAX_FRAME_LEN]) -> (usize, SocketAddr) {
        let start = Instant::now();
        loop {
            if let Some(got) = ep.recv(buf).expect("recv") {
                return got;
            }
            assert!(
                start.elapsed() < WATCHDOG,
                "no datagram within the watchdog"
            );
            ep.wait_readable(Duration::from_millis(100)).expect("poll");
        }
    }

    #[test]
    fn the_default_binds_loopback_on_a_kernel_picked_port() {
        let ep = Endpoint::bind(&EndpointConfig::default()).unwrap();
        assert!(ep.local_addr().ip().is_loopback());
        assert_ne!(ep.local_addr().port(), 0);
    }

    #[test]
    fn an_unspecified_address_is_refused_naming_the_field_unless_allowed() {
        for bind in ["0.0.0.0:0", "[::]:0"] {
            let config = EndpointConfig {
                bind: bind.parse().unwrap(),
                allow_any_interface: false,
            };
            let err = Endpoint::bind(&config).unwrap_err();
            assert!(matches!(err, EndpointError::AnyInterfaceRefused { .. }));
            let text = err.to_string();
            assert!(text.contains(&format!("bind = {bind}")), "{text}");
            assert!(text.contains("allow_any_interface = true"), "{text}");
        }
        // Allowed, it passes the policy (binding itself is the kernel's business; an
        // ephemeral port on 0.0.0.0 is not reachable from outside a test run for long).
        let allowed = EndpointConfig {
            bind: "0.0.0.0:0".parse().unwrap(),
            allow_any_interface: true,
        };
        assert!(allowed.validate().is_ok());
    }

    #[test]
    fn the_config_reads_from_toml_with_defaults_and_refuses_unknown_keys() {
        let c: EndpointConfig = toml::from_str("").unwrap();
        assert_eq!(c, EndpointConfig::default());
        let c: EndpointConfig = toml::from_str("bind = \"127.0.0.1:7000\"").unwrap();
        assert_eq!(c.bind, "127.0.0.1:7000".parse().unwrap());
        assert!(!c.allow_any_interface);
        let err = toml::from_str::<EndpointConfig>("bind_addr = \"127.0.0.1:1\"").unwrap_err();
        assert!(err.to_string().contains("bind_addr"), "{err}");
    }

    #[test]
    fn recv_is_none_when_nothing_waits_and_a_datagram_arrives_with_its_sender() {
        let a = Endpoint::bind(&EndpointConfig::default()).unwrap();
        let b = Endpoint::bind(&EndpointConfig::default()).unwrap();
        let mut buf = [0u8; MAX_FRAME_LEN];
        assert!(b.recv(&mut buf).unwrap().is_none());
        assert!(!b.wait_readable(Duration::from_millis(1)).unwrap());
        let mut out = [0u8; MAX_FRAME_LEN];
        let frame = Frame::new(Message::Arm(Arm { session_id: 42 }));
        let sent = a.send_frame(&frame, &mut out, b.local_addr()).unwrap();
        assert_eq!(sent, Kind::Arm.frame_len());
        let (len, from) = recv_within(&b, &mut buf);
        assert_eq!((len, from), (sent, a.local_addr()));
        assert_eq!(decode_received(&buf, len), Ok(frame));
    }

    #[test]
    fn a_datagram_longer_than_any_frame_is_refused_with_its_true_length() {
        let a = Endpoint::bind(&EndpointConfig::default()).unwrap();
        let b = Endpoint::bind(&EndpointConfig::default()).unwrap();
        // A valid Command (56 bytes, MAX_FRAME_LEN) and one byte more: cut to the buffer
        // it would decode; whole it must not.
        let mut frame_buf = [0u8; MAX_FRAME_LEN];
        let command = Frame::new(Message::Command(Command {
            answers_tick: 1,
            for_tick: 1,
            u_vcm_v: 0.0,
            u_pzt_v: 0.0,
            host_rx_ns: 0,
            host_tx_ns: 0,
            flags: 0,
        }));
        let datagram = encode(&command, &mut frame_buf).unwrap().to_vec();
        assert_eq!(datagram.len(), MAX_FRAME_LEN);
        let mut long = datagram.clone();
        long.push(0);
        a.send_to(&long, b.local_addr()).unwrap();
        let mut buf = [0u8; MAX_FRAME_LEN];
        let (len, _) = recv_within(&b, &mut buf);
        assert_eq!(len, MAX_FRAME_LEN + 1);
        assert_eq!(buf[..], datagram[..]);
        assert_eq!(
            decode_received(&buf, len),
            Err(DecodeError::BodyLength {
                kind: Kind::Command,
                found: MAX_FRAME_LEN + 1 - HEADER_LEN,
                expected: Kind::Command.body_len(),
            })
        );
        assert_eq!(decode_received(&buf, len), decode(&long));
        // A long datagram with a bad header is refused for its header, as decode would.
        let mut junk = vec![0u8; 200];
        junk[..4].copy_from_slice(b"XXXX");
        a.send_to(&junk, b.local_addr()).unwrap();
        let (len, _) = recv_within(&b, &mut buf);
        assert_eq!(len, 200);
        assert_eq!(decode_received(&buf, len), decode(&junk));
    }

    #[test]
    fn wait_any_readable_names_the_socket_that_is_readable() {
        let a = Endpoint::bind(&EndpointConfig::default()).unwrap();
        let b = Endpoint::bind(&EndpointConfig::default()).unwrap();
        let c = Endpoint::bind(&EndpointConfig::default()).unwrap();
        c.send_to(b"x", b.local_addr()).unwrap();
        let start = Instant::now();
        let ready = loop {
            let ready =
                wait_any_readable([a.socket().as_fd(), b.socket().as_fd()], WATCHDOG).unwrap();
            if ready != [false, false] || start.elapsed() > WATCHDOG {
                break ready;
            }
        };
        assert_eq!(ready, [false, true]);
    }
}
