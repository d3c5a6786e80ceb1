//! The report's pictures and page, from an [`Analysis`](crate::Analysis).

mod html;
#[allow(clippy::module_inception)]
mod page;
mod pictures;

pub(crate) use page::Page;
pub use page::Pictures;
