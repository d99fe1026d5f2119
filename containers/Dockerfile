# The dolfinx_leuko environment for Docker users: the same Debian trixie packages as the
# root-filesystem builder (containers/rootfs.sh), from the one list containers/packages.txt.
#   docker build -f containers/Dockerfile -t dolfinx_leuko .
#   docker run --rm -it -v "$PWD/results:/opt/dolfinx_leuko/results" dolfinx_leuko ./leuko run
FROM debian:trixie
COPY containers/packages.txt /tmp/packages.txt
RUN apt-get update \
    && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
       $(sed -e 's/#.*//' -e 's/[[:space:]]//g' -e '/^$/d' /tmp/packages.txt) \
    && rm -rf /var/lib/apt/lists/*
ENV OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 \
    OMPI_MCA_btl=self,vader OMPI_MCA_rmaps_base_oversubscribe=1 \
    OMP_NUM_THREADS=1 MPLBACKEND=Agg LEUKO_NATIVE=1
WORKDIR /opt/dolfinx_leuko
COPY . /opt/dolfinx_leuko
RUN pip install --break-system-packages --no-deps --no-build-isolation -e .
CMD ["./leuko", "run"]
