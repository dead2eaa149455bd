# Debian package `tribors` (CPack DEB): `cpack -G DEB` in a configured and built tree writes
# tribors_<version>_<arch>.deb with tribors-cell, the tribors CLI, the systemd unit,
# sysusers/tmpfiles entries, the GPIO udev rule and the example configs, all under /usr.
# Depends are computed by dpkg-shlibdeps (Debian package dpkg-dev). cpack packages what is
# built; it does not build (Ninja): build tribors and tribors-cell first.
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME tribors)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_VENDOR "tribors")
set(CPACK_PACKAGE_CONTACT "tribors maintainers <tribors@localhost>" CACHE STRING
    "Maintainer field of the Debian package")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
    "industrial part recognition from 3D wireframe models, with a PLC-facing cell service")
set(CPACK_PACKAGE_DESCRIPTION
    "tribors-cell recognizes a trained part in every camera frame (GigE Vision, V4L2, replay)\n\
and reports pass/reject and the pose to the PLC over Modbus TCP and GPIO. It runs as the\n\
systemd service tribors-cell@<config>. The tribors command trains models and evaluates them.")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "systemd, udev")
set(CPACK_DEBIAN_PACKAGE_SUGGESTS "gpiod")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    ${TRIBORS_ROOT}/systemd/debian/postinst ${TRIBORS_ROOT}/systemd/debian/prerm
    ${TRIBORS_ROOT}/systemd/debian/postrm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION TRUE)
set(CPACK_STRIP_FILES ON)
# The source package is not used (CPackSourceConfig would archive the build trees too).
set(CPACK_SOURCE_IGNORE_FILES "/build/;/out/;/\\\\.git/")
include(CPack)
