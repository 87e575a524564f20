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
