//! The link between the UAVs' filters, through dgcc-core's wire format
//! (`dgcc_core::wire`: postcard payload, CRC-32, COBS, unsigned frames):
//! each sender encodes its message into its frame buffer, each receiver
//! decodes (and checks) the frames of the others with its own
//! `wire::Receiver`, which keeps the per-sender epoch table.

use dgcc_core::wire::{self, Auth, EncodeError, WireError};
use dgcc_core::{Checked, Message};

/// Largest frame of the sweep: `f32`, L = 4 (N = 24), unsigned.
pub const FRAME_MAX: usize = wire::max_frame_len(4, 24, Auth::None);

/// Why a frame was not sent or not received.
#[derive(Debug, Clone, Copy)]
pub enum LinkError {
    Encode(EncodeError),
    Wire(WireError),
}

impl LinkError {
    /// Prints the reason as an `ERROR` line.
    pub fn report(&self) {
        match self {
            LinkError::Encode(e) => semihosting::println!("ERROR encode: {:?}", e),
            LinkError::Wire(e) => semihosting::println!("ERROR wire: {:?}", e),
        }
    }
}

/// One sender's frame buffer: the bytes on the air.
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    len: usize,
    bytes: [u8; FRAME_MAX],
}

impl Frame {
    pub const EMPTY: Self = Frame {
        len: 0,
        bytes: [0; FRAME_MAX],
    };

    /// Encodes `m` into the buffer (COBS frame, delimiter included).
    #[inline(never)]
    pub fn encode<const N: usize>(&mut self, m: &Message<f32, N>) -> Result<(), LinkError> {
        self.len = 0;
        self.len = wire::encode(m, &mut self.bytes).map_err(LinkError::Encode)?;
        Ok(())
    }

    /// Nothing sent this epoch.
    pub fn clear(&mut self) {
        self.len = 0;
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Decodes the frame at receiver `rx` into `out` without the content
    /// check, which `Node::fuse_refs` runs (dgcc-robust: within its
    /// containment test's factorisation).
    #[inline(never)]
    pub fn decode_raw_into<const L: usize, const N: usize>(
        &self,
        rx: &mut wire::Receiver<L>,
        out: &mut Message<f32, N>,
    ) -> Result<(), LinkError> {
        rx.receive_raw_into::<f32, N>(&self.bytes[..self.len], out)
            .map_err(LinkError::Wire)
    }

    /// Decodes and checks the frame at receiver `rx` into `out`: a
    /// [`Checked`] message, which fusion does not factorise again.
    #[inline(never)]
    pub fn decode_into<const L: usize, const N: usize>(
        &self,
        rx: &mut wire::Receiver<L>,
        out: &mut Checked<f32, N>,
    ) -> Result<(), LinkError> {
        rx.receive_into_checked::<f32, N>(&self.bytes[..self.len], out)
            .map_err(LinkError::Wire)
    }
}

/// A slot a received message is decoded into, and how fusion takes it:
/// [`Checked`] (the receiver checks the content; `Node::fuse_checked`) for
/// the paper's eight, [`Message`] (the receiver does not;
/// `Node::fuse_refs` checks it, for dgcc-robust within the containment
/// test) for dgcc-robust, so that no configuration factorises a received
/// information matrix twice.
pub trait Slot<const N: usize>: Copy {
    /// An empty slot (sender 255, which fusion refuses).
    fn empty() -> Self;
    /// Empties the slot.
    fn clear(&mut self);
    /// The message held.
    fn message(&self) -> &Message<f32, N>;
    /// Decodes `frame` into the slot (emptied on error).
    fn decode<const L: usize>(
        &mut self,
        frame: &Frame,
        rx: &mut wire::Receiver<L>,
    ) -> Result<(), LinkError>;
    /// Fuses `own` (unless empty) and the slots in `inbox` (ascending sender).
    fn fuse<const L: usize, const B: usize, const M: usize>(
        node: &mut dgcc_core::Node<f32, L, N, B, M>,
        own: &Checked<f32, N>,
        inbox: &[&Self],
    ) -> Result<dgcc_core::FuseReport<f32, L>, dgcc_core::Error>;
}

impl<const N: usize> Slot<N> for Checked<f32, N> {
    fn empty() -> Self {
        Checked::empty()
    }
    fn clear(&mut self) {
        Checked::clear(self);
    }
    fn message(&self) -> &Message<f32, N> {
        Checked::message(self)
    }
    fn decode<const L: usize>(
        &mut self,
        frame: &Frame,
        rx: &mut wire::Receiver<L>,
    ) -> Result<(), LinkError> {
        frame.decode_into::<L, N>(rx, self)
    }
    fn fuse<const L: usize, const B: usize, const M: usize>(
        node: &mut dgcc_core::Node<f32, L, N, B, M>,
        own: &Checked<f32, N>,
        inbox: &[&Self],
    ) -> Result<dgcc_core::FuseReport<f32, L>, dgcc_core::Error> {
        let mut all: heapless::Vec<&Checked<f32, N>, L> = heapless::Vec::new();
        let own = (own.message().sender != u8::MAX).then_some(&own);
        for m in own.into_iter().chain(inbox) {
            let _ = all.push(m);
        }
        node.fuse_checked(&all)
    }
}

impl<const N: usize> Slot<N> for Message<f32, N> {
    fn empty() -> Self {
        Checked::empty().into_message()
    }
    fn clear(&mut self) {
        self.sender = u8::MAX;
    }
    fn message(&self) -> &Message<f32, N> {
        self
    }
    fn decode<const L: usize>(
        &mut self,
        frame: &Frame,
        rx: &mut wire::Receiver<L>,
    ) -> Result<(), LinkError> {
        frame.decode_raw_into::<L, N>(rx, self)
    }
    fn fuse<const L: usize, const B: usize, const M: usize>(
        node: &mut dgcc_core::Node<f32, L, N, B, M>,
        own: &Checked<f32, N>,
        inbox: &[&Self],
    ) -> Result<dgcc_core::FuseReport<f32, L>, dgcc_core::Error> {
        let mut all: heapless::Vec<&Message<f32, N>, L> = heapless::Vec::new();
        let own = own.message();
        let own = (own.sender != u8::MAX).then_some(&own);
        for m in own.into_iter().chain(inbox) {
            let _ = all.push(m);
        }
        node.fuse_refs(&all)
    }
}
