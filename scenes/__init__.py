"""Scene files shipped with warpfly (TOML); see warpfly.scene."""
