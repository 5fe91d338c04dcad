/*
 * twin_vtk.c - ParaView files of the twin's state: the zones of a specimen's continuum as a VTK
 * unstructured grid (.vtu: grid points with their displacement, zones with their strain,
 * eigenstrain and, for mc gravel, whether they yield), and a .pvd collection over time. The
 * DEM particles are written by twin_dem_couple.c (.vtp). Quarter models are written as the
 * quarter they are (ParaView's Reflect filter mirrors them about x = L/2 and y = W/2).
 */
#include "twin_internal.h"

#include <stdlib.h>
#include <string.h>

int tw_fd_vtk(const struct tw_fd *fd, const char *path, const double *u0)
{
	static const int order[8] = {0, 1, 3, 2, 4, 5, 7, 6}; /* ours (x fastest) -> VTK hex */
	FILE *f = fopen(path, "w");

	(void)u0;
	if (!f)
		return tc_err(-errno, "%s: cannot write: %s", path, strerror(errno));
	fprintf(f, "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" "
		   "byte_order=\"LittleEndian\">\n<UnstructuredGrid>\n");
	fprintf(f, "<Piece NumberOfPoints=\"%d\" NumberOfCells=\"%d\">\n", fd->nnode, fd->nzone);
	fprintf(f, "<Points><DataArray type=\"Float64\" NumberOfComponents=\"3\" "
		   "format=\"ascii\">\n");
	for (int b = 0; b < fd->nblk; b++) {
		const struct tw_block *B = &fd->blk[b];
		double hz = b == 0 ? fd->h[2] : fd->Hg / B->nz;

		for (int k = 0; k <= B->nz; k++)
			for (int j = 0; j <= B->ny; j++)
				for (int i = 0; i <= B->nx; i++)
					fprintf(f, "%.6g %.6g %.6g\n", B->origin[0] + i * fd->h[0],
						B->origin[1] + j * fd->h[1], B->origin[2] + k * hz);
	}
	fprintf(f, "</DataArray></Points>\n<Cells>\n<DataArray type=\"Int32\" "
		   "Name=\"connectivity\" format=\"ascii\">\n");
	for (int z = 0; z < fd->nzone; z++) {
		for (int c = 0; c < 8; c++)
			fprintf(f, "%d ", fd->zn[z][order[c]]);
		fputc('\n', f);
	}
	fprintf(f, "</DataArray>\n<DataArray type=\"Int32\" Name=\"offsets\" format=\"ascii\">\n");
	for (int z = 0; z < fd->nzone; z++)
		fprintf(f, "%d\n", 8 * (z + 1));
	fprintf(f, "</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n");
	for (int z = 0; z < fd->nzone; z++)
		fprintf(f, "12\n");
	fprintf(f, "</DataArray>\n</Cells>\n<PointData Vectors=\"displacement\">\n"
		   "<DataArray type=\"Float64\" Name=\"displacement\" NumberOfComponents=\"3\" "
		   "format=\"ascii\">\n");
	for (int n = 0; n < fd->nnode; n++) {
		for (int c = 0; c < 3; c++) {
			int e = fd->eq[3 * n + c];
			fprintf(f, "%.6g ", e < 0 ? 0.0 : fd->u[e]);
		}
		fputc('\n', f);
	}
	fprintf(f, "</DataArray>\n</PointData>\n<CellData Scalars=\"eigenstrain\">\n"
		   "<DataArray type=\"Float64\" Name=\"strain\" NumberOfComponents=\"6\" "
		   "format=\"ascii\">\n");
	for (int z = 0; z < fd->nzone; z++) {
		double e[6];
		tw_fd_zone_strain(fd, z, e);
		fprintf(f, "%.6g %.6g %.6g %.6g %.6g %.6g\n", e[0], e[1], e[2], e[3], e[4], e[5]);
	}
	fprintf(f, "</DataArray>\n<DataArray type=\"Float64\" Name=\"eigenstrain\" "
		   "format=\"ascii\">\n");
	for (int z = 0; z < fd->nzone; z++)
		fprintf(f, "%.6g\n", fd->eps[z]);
	fprintf(f, "</DataArray>\n<DataArray type=\"UInt8\" Name=\"material\" format=\"ascii\">\n");
	for (int z = 0; z < fd->nzone; z++)
		fprintf(f, "%d\n", fd->zmat[z]);
	fprintf(f, "</DataArray>\n<DataArray type=\"UInt8\" Name=\"yield\" format=\"ascii\">\n");
	for (int z = 0; z < fd->nzone; z++)
		fprintf(f, "%d\n", fd->yield[z]);
	fprintf(f, "</DataArray>\n</CellData>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
	if (fclose(f) != 0)
		return tc_err(-EIO, "%s: write failed", path);
	return 0;
}

int tc_twin_write_pvd(const char *dir, const double *t, int nframes, int with_particles)
{
	static const char *const names[] = {"free", "composite", "reference"};
	char path[TC_PATH_LEN * 2];
	FILE *f;

	snprintf(path, sizeof(path), "%s/twin.pvd", dir);
	f = fopen(path, "w");
	if (!f)
		return tc_err(-errno, "%s: cannot write: %s", path, strerror(errno));
	fprintf(f, "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n"
		   "<Collection>\n");
	for (int i = 0; i < nframes; i++) {
		for (int s = 0; s < 3; s++)
			fprintf(f, "<DataSet timestep=\"%g\" part=\"%d\" file=\"%s_%04d.vtu\"/>\n",
				t[i], s, names[s], i);
		if (with_particles)
			fprintf(f, "<DataSet timestep=\"%g\" part=\"3\" "
				   "file=\"composite_particles_%04d.vtp\"/>\n",
				t[i], i);
	}
	fprintf(f, "</Collection>\n</VTKFile>\n");
	return fclose(f) == 0 ? 0 : tc_err(-EIO, "%s: write failed", path);
}
