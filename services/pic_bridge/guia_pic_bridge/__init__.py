"""guia_pic_bridge."""
