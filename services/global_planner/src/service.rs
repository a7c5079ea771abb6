//! The mesh adapter: filled in when guia-mesh lands.
